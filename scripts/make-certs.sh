#!/usr/bin/env bash
# Makes a certificate authority and one certificate per vrc identity in DIR, with the openssl CLI:
#   DIR/ca.pem, DIR/ca.key                the CA (self-signed, EC P-256)
#   DIR/NAME.pem, DIR/NAME.key            for NAME in collisiond planner machinebox operator viewer
# Each leaf certificate carries the URI SAN spiffe://vrc/NAME (the identity the servers see, see
# internal/rpc/tls.h) and the DNS SANs localhost, NAME and the Kubernetes service names
# NAME.vrc.svc(.cluster.local) (machinebox: also machinebox-arm-left/-right, the compose stack's
# per-robot boxes), plus the IP SAN 127.0.0.1, so that it serves as a server's and as a
# client's certificate on loopback, in Compose and in the cluster.
#
#   scripts/make-certs.sh DIR [--days N] [--names "a b c"] [--ca-subject "/CN=..."]
# An existing DIR/ca.pem and DIR/ca.key are kept (new leaves are signed by them): run it again to
# renew the leaves, or with --names NAME to make one more identity. Prints nothing on success.
set -euo pipefail

usage() { echo "usage: $0 DIR [--days N] [--names \"NAME ...\"] [--ca-subject SUBJECT]" >&2; exit 2; }
[[ $# -ge 1 ]] || usage
dir=$1; shift
days=365
names="collisiond planner machinebox operator viewer"
ca_subject="/CN=vrc test CA"
while [[ $# -gt 0 ]]; do
  case $1 in
    --days) days=${2:?}; shift 2 ;;
    --names) names=${2:?}; shift 2 ;;
    --ca-subject) ca_subject=${2:?}; shift 2 ;;
    *) usage ;;
  esac
done
command -v openssl >/dev/null || { echo "$0: openssl not found" >&2; exit 1; }
mkdir -p "$dir"
umask 077
# ossl ARGS...: openssl, quiet unless it fails (then its messages and exit 1).
ossl() {
  local log
  log=$(mktemp)
  if ! openssl "$@" 2>"$log" >/dev/null; then
    echo "$0: openssl $1 failed:" >&2
    cat "$log" >&2
    rm -f "$log"
    exit 1
  fi
  rm -f "$log"
}
[[ $days =~ ^[1-9][0-9]*$ ]] || { echo "$0: --days must be a positive integer, got '$days'" >&2; exit 2; }

if [[ ! -f $dir/ca.pem || ! -f $dir/ca.key ]]; then
  ossl req -x509 -newkey ec -pkeyopt ec_paramgen_curve:P-256 -nodes -sha256 -days "$days" \
    -subj "$ca_subject" -keyout "$dir/ca.key" -out "$dir/ca.pem" \
    -addext "basicConstraints=critical,CA:TRUE" -addext "keyUsage=critical,keyCertSign,cRLSign"
fi

for name in $names; do
  # The machine box's certificate also names every robot's box (compose's services
  # machinebox-arm-left/-right share it; in the cluster each has its own, components/tls).
  boxes=""
  if [[ $name == machinebox ]]; then
    for b in machinebox-arm-left machinebox-arm-right; do boxes="$boxes,DNS:$b,DNS:$b.vrc.svc.cluster.local"; done
  fi
  ext=$(mktemp)
  cat >"$ext" <<EXT
basicConstraints=critical,CA:FALSE
keyUsage=critical,digitalSignature,keyEncipherment
extendedKeyUsage=serverAuth,clientAuth
subjectAltName=URI:spiffe://vrc/$name,DNS:localhost,DNS:$name,DNS:$name.vrc.svc,DNS:$name.vrc.svc.cluster.local$boxes,IP:127.0.0.1
EXT
  # Written beside and renamed into place, key before certificate: a server watching the files
  # (--tls-cert, --tls-key) never reads a half-written file.
  ossl req -new -newkey ec -pkeyopt ec_paramgen_curve:P-256 -nodes -subj "/CN=$name" \
    -keyout "$dir/.$name.key.new" -out "$dir/.$name.csr"
  ossl x509 -req -in "$dir/.$name.csr" -CA "$dir/ca.pem" -CAkey "$dir/ca.key" \
    -set_serial "0x$(openssl rand -hex 16)" -days "$days" -sha256 -extfile "$ext" \
    -out "$dir/.$name.pem.new"
  rm -f "$ext" "$dir/.$name.csr"
  mv -f "$dir/.$name.key.new" "$dir/$name.key"
  mv -f "$dir/.$name.pem.new" "$dir/$name.pem"
done
chmod 644 "$dir"/*.pem
