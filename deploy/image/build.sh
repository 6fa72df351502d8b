#!/usr/bin/env bash
# Builds the vrc image (Containerfile at the repo root) with podman on this machine and smoke-tests
# it (deploy/image/smoke.sh). No image registry is reachable from here, so the Debian 12 base is
# made on this machine: debootstrap (minbase) from the Debian mirror this machine's apt already
# uses, then `podman import` as localhost/debian-base:bookworm.
#
# Usage: deploy/image/build.sh [--no-smoke] [--rebuild-base]
#   --no-smoke      build only
#   --rebuild-base  debootstrap again even if the cached base tarball exists
# Environment: VRC_IMAGE (default vrc:latest), VRC_BASE_IMAGE (default
#   localhost/debian-base:bookworm), VRC_IMAGE_CACHE (default /var/cache/vrc-image: the
#   debootstrap tarball, kept outside the repo so a second run skips the ~3 min debootstrap),
#   JOBS (compile jobs inside the build, default 2).
# Needs root (debootstrap, rootful podman; it installs podman, runc, iptables, debootstrap with
# apt when missing). podman runs with deploy/image/containers.conf (explicit ulimits, runc:
# see the comments there).
# Exit status: 0 when the image is built and every smoke check passed.
set -euo pipefail

HERE="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
ROOT="$(cd "$HERE/../.." && pwd)"
IMAGE="${VRC_IMAGE:-vrc:latest}"
BASE_IMAGE="${VRC_BASE_IMAGE:-localhost/debian-base:bookworm}"
CACHE="${VRC_IMAGE_CACHE:-/var/cache/vrc-image}"
JOBS="${JOBS:-2}"
smoke=1
rebuild_base=0
for a in "$@"; do
  case "$a" in
    --no-smoke) smoke=0 ;;
    --rebuild-base) rebuild_base=1 ;;
    -h | --help) sed -n '2,19p' "${BASH_SOURCE[0]}"; exit 0 ;;
    *) echo "build.sh: unknown argument '$a' (--no-smoke, --rebuild-base)" >&2; exit 2 ;;
  esac
done
export CONTAINERS_CONF="$HERE/containers.conf"
t0=$SECONDS
say() { echo "image: [$((SECONDS - t0))s] $*"; }

if [ "$(id -u)" -ne 0 ]; then
  echo "build.sh: needs root (debootstrap, rootful podman); run it with sudo" >&2
  exit 2
fi

# --- tools ---------------------------------------------------------------------------------------
# podman with runc (crun refuses this host's hybrid cgroups), iptables for netavark's bridge NAT
# (without it every container on a network fails with "netavark: No such file or directory"),
# aardvark-dns for name resolution between containers, debootstrap for the base.
pkgs=(podman runc crun netavark aardvark-dns iptables debootstrap podman-compose uidmap)
missing=()
for p in "${pkgs[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
if [ ${#missing[@]} -gt 0 ]; then
  say "installing ${missing[*]}"
  export DEBIAN_FRONTEND=noninteractive
  apt-get update -q >/dev/null
  apt-get install -y -q --no-install-recommends "${missing[@]}" >/dev/null
fi

# --- base image ----------------------------------------------------------------------------------
# The mirror: the first Debian URI of this machine's apt sources (deb822 or one-line format).
mirror=""
for f in /etc/apt/sources.list.d/*.sources; do
  [ -f "$f" ] || continue
  mirror="$(awk '/^URIs:/ && $2 ~ /debian\/?$/ {print $2; exit}' "$f")"
  [ -n "$mirror" ] && break
done
if [ -z "$mirror" ] && [ -f /etc/apt/sources.list ]; then
  mirror="$(awk '$1 == "deb" && $3 == "bookworm" {print $2; exit}' /etc/apt/sources.list)"
fi
mirror="${mirror:-http://deb.debian.org/debian}"
tarball="$CACHE/debian-bookworm-minbase.tar"
mkdir -p "$CACHE"
if [ "$rebuild_base" -eq 1 ] || [ ! -s "$tarball" ]; then
  say "debootstrap --variant=minbase bookworm from $mirror (about 3 minutes)"
  rootfs="$CACHE/rootfs.tmp"
  rm -rf "$rootfs"
  debootstrap --variant=minbase bookworm "$rootfs" "$mirror" >"$CACHE/debootstrap.log" 2>&1 || {
    tail -20 "$CACHE/debootstrap.log"
    echo "build.sh: debootstrap failed (log: $CACHE/debootstrap.log)" >&2
    exit 1
  }
  # The same apt sources as this machine (bookworm, -updates, -security), so the image's
  # packages are the versions the project is built and tested with here.
  rm -f "$rootfs/etc/apt/sources.list"
  if ls /etc/apt/sources.list.d/debian*.sources >/dev/null 2>&1; then
    cp /etc/apt/sources.list.d/debian*.sources "$rootfs/etc/apt/sources.list.d/"
  else
    cat >"$rootfs/etc/apt/sources.list.d/debian.sources" <<EOF
Types: deb
URIs: $mirror
Suites: bookworm bookworm-updates
Components: main
Signed-By: /usr/share/keyrings/debian-archive-keyring.gpg
EOF
  fi
  # Like Debian's official image: no downloaded .debs or package lists kept in layers.
  cat >"$rootfs/etc/apt/apt.conf.d/docker-clean" <<'EOF'
DPkg::Post-Invoke { "rm -f /var/cache/apt/archives/*.deb /var/cache/apt/archives/partial/*.deb /var/cache/apt/*.bin || true"; };
APT::Update::Post-Invoke { "rm -f /var/cache/apt/archives/*.deb /var/cache/apt/archives/partial/*.deb /var/cache/apt/*.bin || true"; };
Dir::Cache::pkgcache ""; Dir::Cache::srcpkgcache "";
EOF
  echo 'APT::Install-Recommends "false";' >"$rootfs/etc/apt/apt.conf.d/docker-no-recommends"
  rm -rf "$rootfs"/var/cache/apt/archives/*.deb "$rootfs"/var/lib/apt/lists/* "$rootfs"/tmp/*
  tar -C "$rootfs" --numeric-owner -cf "$tarball.tmp" .
  mv "$tarball.tmp" "$tarball"
  rm -rf "$rootfs"
  podman rmi -f "$BASE_IMAGE" >/dev/null 2>&1 || true
  say "base tarball $tarball ($(du -h "$tarball" | cut -f1))"
else
  say "base tarball cached: $tarball ($(du -h "$tarball" | cut -f1); --rebuild-base to redo)"
fi
if ! podman image exists "$BASE_IMAGE"; then
  podman import --change 'CMD ["/bin/bash"]' "$tarball" "$BASE_IMAGE" >/dev/null
  say "imported $BASE_IMAGE"
fi

# --- the image -----------------------------------------------------------------------------------
# Storage: podman's default overlay driver works here (root on ext4), so no --storage-driver=vfs.
# Network: the default bridge (netavark) reaches the mirror, so RUN apt-get needs no
# --network=host. Layers are cached: an unchanged source tree rebuilds in seconds.
say "podman build $IMAGE (FROM $BASE_IMAGE; the first build compiles everything: 20-30 min on 2 cores)"
podman build --ulimit nofile=1024:1024 --ulimit nproc=1024:1024 \
  --build-arg BASE="$BASE_IMAGE" --build-arg JOBS="$JOBS" \
  -t "$IMAGE" -f "$ROOT/Containerfile" "$ROOT"
say "built $IMAGE: $(podman image inspect "$IMAGE" --format '{{.Size}}' | awk '{printf "%.0f MB", $1 / 1e6}')"

if [ "$smoke" -eq 1 ]; then
  bash "$HERE/smoke.sh" "$IMAGE"
fi
say "done"
