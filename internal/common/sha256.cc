#include "internal/common/sha256.h"

#include <openssl/evp.h>

#include <cstring>

#include "internal/common/check.h"

namespace vrc {

struct Sha256::Ctx {
  EVP_MD_CTX* md = nullptr;
};

Sha256::Sha256() : ctx_(std::make_unique<Ctx>()) {
  ctx_->md = EVP_MD_CTX_new();
  VRC_CHECK(ctx_->md != nullptr) << "EVP_MD_CTX_new failed";
  VRC_CHECK(EVP_DigestInit_ex(ctx_->md, EVP_sha256(), nullptr) == 1);
}

Sha256::~Sha256() { EVP_MD_CTX_free(ctx_->md); }

void Sha256::Update(const void* data, size_t size) {
  VRC_CHECK(EVP_DigestUpdate(ctx_->md, data, size) == 1);
}
void Sha256::Update(std::string_view s) { Update(s.data(), s.size()); }
void Sha256::UpdateString(std::string_view s) {
  UpdateInt(static_cast<int64_t>(s.size()));
  Update(s);
}
void Sha256::UpdateDouble(double v) {
  if (v == 0.0) v = 0.0;  // -0.0 and 0.0 describe the same geometry.
  uint64_t bits;
  std::memcpy(&bits, &v, sizeof bits);
  UpdateInt(static_cast<int64_t>(bits));
}
void Sha256::UpdateInt(int64_t v) {
  unsigned char le[8];
  for (int i = 0; i < 8; ++i)
    le[i] = static_cast<unsigned char>((static_cast<uint64_t>(v) >> (8 * i)) & 0xff);
  Update(le, sizeof le);
}

std::string Sha256::HexDigest() {
  unsigned char digest[EVP_MAX_MD_SIZE];
  unsigned int len = 0;
  VRC_CHECK(EVP_DigestFinal_ex(ctx_->md, digest, &len) == 1);
  static constexpr char kHex[] = "0123456789abcdef";
  std::string out;
  out.reserve(2 * len);
  for (unsigned int i = 0; i < len; ++i) {
    out.push_back(kHex[digest[i] >> 4]);
    out.push_back(kHex[digest[i] & 0xf]);
  }
  return out;
}

}  // namespace vrc
