// The normal build's main for a fuzz target: runs LLVMFuzzerTestOneInput once over every regular
// file of the directories (or files) given as arguments, so that the seed corpora and the
// regression inputs of crashes once found run as ordinary ctest tests without libFuzzer. A crash
// is a crash of this process; an input that hangs is caught by the test's TIMEOUT.
//
// Usage: fuzz_TARGET DIR_OR_FILE...  Prints the number of inputs run; exits 1 when an argument is
// neither a file nor a directory, or when no input was found (an empty corpus is a mistake).
#include <algorithm>
#include <cstddef>
#include <cstdint>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <string>
#include <vector>

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size);
extern "C" int LLVMFuzzerInitialize(int* argc, char*** argv) __attribute__((weak));

namespace {

bool RunFile(const std::filesystem::path& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) {
    std::fprintf(stderr, "replay: cannot read %s\n", path.c_str());
    return false;
  }
  const std::vector<char> bytes((std::istreambuf_iterator<char>(in)),
                                std::istreambuf_iterator<char>());
  // A copy in a buffer of exactly the input's size, as libFuzzer gives it (ASan sees overreads).
  std::vector<uint8_t> input(bytes.begin(), bytes.end());
  LLVMFuzzerTestOneInput(input.data(), input.size());
  return true;
}

}  // namespace

int main(int argc, char** argv) {
  if (LLVMFuzzerInitialize != nullptr) LLVMFuzzerInitialize(&argc, &argv);
  int runs = 0;
  for (int i = 1; i < argc; ++i) {
    const std::filesystem::path arg(argv[i]);
    std::error_code ec;
    if (std::filesystem::is_regular_file(arg, ec)) {
      if (!RunFile(arg)) return 1;
      ++runs;
      continue;
    }
    if (!std::filesystem::is_directory(arg, ec)) {
      std::fprintf(stderr, "replay: %s is neither a file nor a directory\n", argv[i]);
      return 1;
    }
    std::vector<std::filesystem::path> files;
    for (const auto& entry : std::filesystem::recursive_directory_iterator(arg, ec)) {
      if (entry.is_regular_file()) files.push_back(entry.path());
    }
    std::sort(files.begin(), files.end());  // a stable order, for reproducible logs
    for (const auto& file : files) {
      std::fprintf(stderr, "replay: %s\n", file.c_str());
      if (!RunFile(file)) return 1;
      ++runs;
    }
  }
  std::printf("replay: %d inputs ran\n", runs);
  return runs > 0 ? 0 : 1;
}
