#!/usr/bin/env bash
# Installs the dependencies, builds vrc and runs every test (unit and cross-program).
# Options: --sanitize address|thread runs them in an ASan+UBSan or TSan build instead.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/build.sh "$@"
build_dir=build
if [ "${1:-}" = "--sanitize" ]; then
  case "$2" in address) build_dir=build-asan ;; thread) build_dir=build-tsan ;; esac
fi
ctest --test-dir "$build_dir" --output-on-failure -j"$(nproc)" --timeout 900
