#!/usr/bin/env bash
# Installs the dependencies (Debian 12) and builds vrc into build/ (binaries in build/bin/).
# Options: --sanitize address|thread builds into build-asan/ or build-tsan/ instead;
# --compiler clang builds with clang into build-clang/ (with -Wthread-safety, see CMakeLists.txt).
set -euo pipefail
cd "$(dirname "$0")/.."
sanitize=""
compiler=""
case "${1:-}" in
  --sanitize) sanitize="${2:?--sanitize needs address or thread}" ;;
  --compiler) compiler="${2:?--compiler needs clang}" ;;
  "") ;;
  *) echo "build.sh: unknown option '$1' (--sanitize address|thread, --compiler clang)" >&2; exit 2 ;;
esac
bash scripts/install-deps.sh
build_dir=build
case "$sanitize" in
  "") ;;
  address) build_dir=build-asan ;;
  thread) build_dir=build-tsan ;;
  *) echo "build.sh: --sanitize takes address or thread, not '$sanitize'" >&2; exit 2 ;;
esac
case "$compiler" in
  "") ;;
  clang) build_dir=build-clang; export CC=clang CXX=clang++ ;;
  *) echo "build.sh: --compiler takes clang, not '$compiler'" >&2; exit 2 ;;
esac
werror=OFF
if [ "${CI:-}" = "true" ] || [ "${VRC_WERROR:-}" = "ON" ]; then werror=ON; fi
cmake -S . -B "$build_dir" -G Ninja -DCMAKE_BUILD_TYPE=RelWithDebInfo -DVRC_WERROR="$werror" \
  -DVRC_SANITIZE="$sanitize" >/dev/null
ninja -C "$build_dir" -j"$(nproc)"
