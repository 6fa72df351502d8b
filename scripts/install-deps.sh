#!/usr/bin/env bash
# Installs the Debian 12 packages that vrc builds, tests and runs with.
# Idempotent: packages already present are skipped by apt. Needs root (or sudo).
set -euo pipefail

PACKAGES=(
  build-essential cmake ninja-build pkg-config git ca-certificates
  clang-format
  # the clang build (scripts/build.sh --compiler clang): -Wthread-safety checks the lock
  # annotations; its libFuzzer runtime builds the fuzz targets (scripts/fuzz.sh), and its
  # FuzzedDataProvider.h serves the targets' replay in the normal build too
  clang
  # RPC layer
  libgrpc++-dev protobuf-compiler-grpc libprotobuf-dev protobuf-compiler grpc-proto
  libabsl-dev
  # math, model, collision
  libeigen3-dev libfcl-dev libccd-dev liburdfdom-dev liburdfdom-headers-dev libassimp-dev
  libyaml-cpp-dev libnanoflann-dev nlohmann-json3-dev
  # the SRDF parser: TinyXML, which urdfdom already links (liburdfdom-dev depends on it)
  libtinyxml-dev
  # peers for the benchmark (OMPL's CMake config needs these Boost parts)
  libompl-dev libboost-serialization-dev libboost-filesystem-dev libboost-system-dev
  libboost-program-options-dev
  # observability: prometheus-cpp's registry and text format; libmicrohttpd serves /metrics
  # (one event-driven thread, so idle or slow clients cannot hold the scrape's workers)
  prometheus-cpp-dev libmicrohttpd-dev
  # tests and benchmarks; openssl makes the test certificates (scripts/make-certs.sh), and
  # Debian's python3-grpcio is a TLS client nobody here wrote (tests/tls_test.cc)
  libgtest-dev libgmock-dev libbenchmark-dev openssl python3-grpcio
  # property tests (tests/property_test.cc)
  librapidcheck-dev
  # deployment checks (tests/deploy/validate.sh): promtool, docker-compose 1.29, nginx -t
  # (on a host with systemd, Debian starts the installed nginx; these machines have none)
  prometheus docker-compose nginx-light
)

# node and npm for the manifest validator; a node already installed (any source) is kept.
if ! command -v node >/dev/null 2>&1 || ! command -v npm >/dev/null 2>&1; then
  PACKAGES+=(nodejs npm)
fi

# The project's npm tools, pinned by their package-lock.json, into the project tree: the manifest
# validator (tools/deploy-validate) and buf curl, a reflection client nobody here wrote
# (tools/grpc-clients, for tests/readme_calls_test.py).
install_deploy_validate() {
  local root dir
  root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)/tools"
  for dir in "$root/deploy-validate" "$root/grpc-clients"; do
    if cmp -s "$dir/package-lock.json" "$dir/node_modules/.vrc-installed-lock" 2>/dev/null; then
      continue
    fi
    echo "install-deps: npm ci in tools/$(basename "$dir")"
    (cd "$dir" && npm ci --no-audit --no-fund --loglevel=error &&
      cp package-lock.json node_modules/.vrc-installed-lock)
  done
}

missing=()
for p in "${PACKAGES[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
if [ ${#missing[@]} -eq 0 ]; then
  echo "install-deps: all ${#PACKAGES[@]} packages present"
  install_deploy_validate
  exit 0
fi
SUDO=""
if [ "$(id -u)" -ne 0 ]; then SUDO="sudo"; fi
echo "install-deps: installing ${missing[*]}"
export DEBIAN_FRONTEND=noninteractive
$SUDO apt-get update -q
$SUDO apt-get install -y -q --no-install-recommends "${missing[@]}"
install_deploy_validate
