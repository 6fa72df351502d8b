# The vrc image: every binary (collisiond, planner, machinebox, hmi, vrcbench) on PATH, the
# bundled data (robot model and meshes, scenes, scenarios) in /opt/vrc/share/vrc, user 10001.
# The command picks the program:
#   podman run --rm vrc:latest collisiond --listen=0.0.0.0:50051
#   podman run --rm vrc:latest hmi status --collisiond HOST:50051
#
# Build (deploy/image/build.sh does this with a base made here by debootstrap, since no registry
# is reachable from this machine; elsewhere the default base works as is):
#   podman build --ulimit nofile=1024:1024 --ulimit nproc=1024:1024 \
#     --build-arg BASE=localhost/debian-base:bookworm -t vrc:latest -f Containerfile .
#
# Layout: the binaries find their data at ../share/vrc beside the executable
# (internal/cli/problem.cc, DataDir(): /proc/self/exe -> /opt/vrc/bin -> /opt/vrc/share/vrc), so
# the image needs no VRC_DATA_DIR and no source tree; VRC_DATA_DIR is still set, so the path is
# visible to an operator (`podman inspect`), and it is the same directory.

ARG BASE=docker.io/library/debian:bookworm

# --- build stage: the Debian 12 -dev packages of scripts/install-deps.sh and a cmake build ------
FROM ${BASE} AS build
ENV DEBIAN_FRONTEND=noninteractive
# The build packages of scripts/install-deps.sh, minus what only the tests/deploy checks and
# formatting need (prometheus, docker-compose, nginx, node, clang-format). GTest, benchmark and
# OMPL stay: the top-level CMakeLists.txt find_package()s them as REQUIRED.
RUN apt-get update -q && apt-get install -y -q --no-install-recommends \
      build-essential cmake ninja-build pkg-config ca-certificates \
      libgrpc++-dev protobuf-compiler-grpc libprotobuf-dev protobuf-compiler grpc-proto \
      libabsl-dev \
      libeigen3-dev libfcl-dev libccd-dev liburdfdom-dev liburdfdom-headers-dev libassimp-dev \
      libyaml-cpp-dev libnanoflann-dev nlohmann-json3-dev libtinyxml-dev \
      libompl-dev libboost-serialization-dev libboost-filesystem-dev libboost-system-dev \
      libboost-program-options-dev \
      prometheus-cpp-dev \
      libgtest-dev libgmock-dev libbenchmark-dev \
      ccache \
    && rm -rf /var/lib/apt/lists/*

WORKDIR /src
# Only what the build reads (.containerignore keeps build trees, .git and node_modules out).
COPY CMakeLists.txt ./
COPY cmake cmake
COPY proto proto
COPY internal internal
COPY tools tools
COPY cmd cmd
COPY tests tests
COPY data data
# VRC_TARGETS: the programs and the bundled data; tests are not built (they are the CI's job).
# JOBS: parallel compile jobs (the default 2 fits a 2-core machine; each gRPC unit needs ~1 GB).
ARG VRC_TARGETS="collisiond planner machinebox hmi vrcbench vrc_robot_data vrc_data"
ARG JOBS=2
# Any change under the copied sources reruns this whole step (a fresh /build), so the compiler
# output is kept in a build cache mount across image builds (ccache: podman/buildah and BuildKit
# keep it on the build host, it is not part of any layer): a rebuild after a few edited files
# recompiles those files only; the build tree (GBs of objects) is then dropped, so no layer keeps
# it. Debug info is of no use at run time and triples the image (the
# binaries are 55-77 MB each with it): ship them stripped.
ENV CCACHE_DIR=/ccache CCACHE_MAXSIZE=3G
RUN --mount=type=cache,target=/ccache,id=vrc-ccache \
    cmake -S . -B /build -G Ninja -DCMAKE_BUILD_TYPE=RelWithDebInfo -DVRC_WERROR=ON \
      -DCMAKE_C_COMPILER_LAUNCHER=ccache -DCMAKE_CXX_COMPILER_LAUNCHER=ccache >/dev/null \
    && cmake --build /build -j"${JOBS}" --target ${VRC_TARGETS} \
    && ccache --show-stats | grep -iE 'hits|misses' | head -4 \
    && mkdir -p /opt/vrc/bin /opt/vrc/share \
    && for t in ${VRC_TARGETS}; do \
         if [ -x "/build/bin/$t" ]; then cp "/build/bin/$t" /opt/vrc/bin/; fi; \
       done \
    && strip --strip-debug /opt/vrc/bin/* \
    && cp -r /build/share/vrc /opt/vrc/share/vrc \
    && rm -rf /build

# --- runtime stage: only the shared libraries the binaries link ---------------------------------
FROM ${BASE}
ENV DEBIAN_FRONTEND=noninteractive
# The runtime packages of what the binaries link (ldd build/bin/* | dpkg -S: gRPC, protobuf,
# Abseil, FCL and its ccd/octomap, urdfdom, assimp, yaml-cpp, OMPL (vrcbench), prometheus-cpp,
# libmicrohttpd, OpenSSL, re2, c-ares, Boost); apt pulls in their own dependencies. The check below fails the
# build if a binary still misses a library.
RUN apt-get update -q && apt-get install -y -q --no-install-recommends \
      libabsl20220623 libgrpc++1.51 libgrpc29 libprotobuf32 libc-ares2 libre2-9 libssl3 \
      libfcl0.7 libccd2 liboctomap1.9 liburdfdom-model3.0 libconsole-bridge1.0 libtinyxml2.6.2v5 \
      libassimp5 libyaml-cpp0.7 libompl16 libboost-serialization1.74.0 libboost-filesystem1.74.0 \
      libprometheus-cpp-core1.0 libmicrohttpd12 \
    && rm -rf /var/lib/apt/lists/* /var/cache/apt/*.bin

COPY --from=build /opt/vrc /opt/vrc
# The user of the manifests (runAsUser 10001) and the box's candump directory, owned by it so that
# a fresh named volume mounted there takes that ownership.
RUN if ldd /opt/vrc/bin/* | grep 'not found'; then echo "missing runtime libraries" >&2; exit 1; fi \
    && for b in collisiond planner machinebox hmi; do \
         test -x "/opt/vrc/bin/$b" || { echo "no /opt/vrc/bin/$b" >&2; exit 1; }; \
       done \
    && test -f /opt/vrc/share/vrc/robots/powercube6/powercube6.urdf \
    && test -f /opt/vrc/share/vrc/scenarios/pick-place.yaml \
    && groupadd --system --gid 10001 vrc \
    && useradd --system --uid 10001 --gid 10001 --home-dir /nonexistent --no-create-home \
         --shell /usr/sbin/nologin vrc \
    && mkdir -p /var/log/vrc && chown 10001:10001 /var/log/vrc

ENV PATH=/opt/vrc/bin:/usr/local/sbin:/usr/local/bin:/usr/sbin:/usr/bin:/sbin:/bin \
    VRC_DATA_DIR=/opt/vrc/share/vrc
USER 10001:10001
WORKDIR /var/log/vrc
# gRPC and metrics ports: collisiond 50051/9151, planner 50052/9152, machinebox 50053/9153.
EXPOSE 50051 50052 50053 9151 9152 9153
# No ENTRYPOINT: the command is the program and its flags.
CMD ["hmi", "--help"]
