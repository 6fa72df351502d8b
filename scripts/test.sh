#!/usr/bin/env bash
# Installs the dependencies, builds vrc and runs every test (unit and cross-program).
# Options: --sanitize address|thread runs them in an ASan+UBSan or TSan build instead;
# --compiler clang in the clang build.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/build.sh "$@"
build_dir=build
if [ "${1:-}" = "--sanitize" ]; then
  case "$2" in
    address) build_dir=build-asan ;;
    thread)
      build_dir=build-tsan
      # Debian's gRPC, Abseil and protobuf are not built for TSan: see the file.
      export TSAN_OPTIONS="suppressions=$PWD/scripts/tsan.supp ${TSAN_OPTIONS:-}"
      ;;
  esac
elif [ "${1:-}" = "--compiler" ]; then
  build_dir=build-clang
fi
ctest --test-dir "$build_dir" --output-on-failure -j"$(nproc)" --timeout 900
