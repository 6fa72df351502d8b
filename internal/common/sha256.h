// Incremental SHA-256 (OpenSSL's EVP interface) for content hashes of models and scenes: two
// processes that hash the same content get the same hex digest, whatever files it came from.
#pragma once

#include <cstdint>
#include <memory>
#include <string>
#include <string_view>

namespace vrc {

class Sha256 {
 public:
  Sha256();
  ~Sha256();
  Sha256(const Sha256&) = delete;
  Sha256& operator=(const Sha256&) = delete;

  void Update(const void* data, size_t size);
  void Update(std::string_view s);
  // Hashes the length first so that ("ab","c") and ("a","bc") differ.
  void UpdateString(std::string_view s);
  void UpdateDouble(double v);  // bit pattern, with -0.0 folded to 0.0
  void UpdateInt(int64_t v);
  // Lower-case hex digest (64 characters). The hasher must not be used afterwards.
  std::string HexDigest();

 private:
  struct Ctx;
  std::unique_ptr<Ctx> ctx_;
};

}  // namespace vrc
