# Mutual TLS and the authorization policy for the compose stack, on top of docker-compose.yml:
#   scripts/make-certs.sh deploy/compose/certs          # CA + one certificate per identity
#   sudo chown -R 10001:10001 deploy/compose/certs      # the containers run as 10001; keys are 0600
#   docker compose -f docker-compose.yml -f compose.tls.yml up -d
#   hmi status --planner 127.0.0.1:50052 --tls-cert deploy/compose/certs/operator.pem \
#       --tls-key deploy/compose/certs/operator.key --tls-ca deploy/compose/certs/ca.pem
# The certificate directory is mounted whole: a certificate renewed by running make-certs.sh again
# (its files are renamed into place) is picked up within --tls-reload-s, no restart. The
# certificates name localhost and 127.0.0.1 as well as each service, so hmi on the host reaches
# the published ports. Every other setting is the base file's; the commands are repeated because
# compose replaces a command list, it does not merge it (tests/deploy/validate.sh runs these
# commands on the real binaries).
version: "3.8"

x-tls-volumes: &tls-volumes
  - ./certs:/etc/vrc/tls:ro
  - ../security:/etc/vrc/authz:ro

services:
  collisiond:
    command:
      - collisiond
      - --listen=0.0.0.0:50051
      - --metrics-listen=0.0.0.0:9151
      - --threads=1
      - --robot=none
      - --model-cache-mib=64
      - --tls-cert=/etc/vrc/tls/collisiond.pem
      - --tls-key=/etc/vrc/tls/collisiond.key
      - --tls-ca=/etc/vrc/tls/ca.pem
      - --authz-policy=/etc/vrc/authz/authz-policy.yaml
    volumes: *tls-volumes

  planner:
    command:
      - planner
      - --listen=0.0.0.0:50052
      - --metrics-listen=0.0.0.0:9152
      - --robots=/etc/vrc/robots/robots.yaml
      - --scene=/opt/vrc/share/vrc/scenes/pick-place.yaml
      - --collision=batch
      - --collision-target=dns:///collisiond:50051
      - --tls-cert=/etc/vrc/tls/planner.pem
      - --tls-key=/etc/vrc/tls/planner.key
      - --tls-ca=/etc/vrc/tls/ca.pem
      - --authz-policy=/etc/vrc/authz/authz-policy.yaml
    volumes: *tls-volumes

  # Both boxes share the machinebox certificate (it names machinebox-arm-left/-right too).
  machinebox-arm-left:
    command:
      - machinebox
      - --listen=0.0.0.0:50053
      - --metrics-listen=0.0.0.0:9153
      - --can=virtual
      - --can-log=/var/log/vrc/arm-left.candump
      - --tls-cert=/etc/vrc/tls/machinebox.pem
      - --tls-key=/etc/vrc/tls/machinebox.key
      - --tls-ca=/etc/vrc/tls/ca.pem
      - --authz-policy=/etc/vrc/authz/authz-policy.yaml
    volumes:
      - candump:/var/log/vrc
      - ./certs:/etc/vrc/tls:ro
      - ../security:/etc/vrc/authz:ro

  machinebox-arm-right:
    command:
      - machinebox
      - --listen=0.0.0.0:50053
      - --metrics-listen=0.0.0.0:9153
      - --can=virtual
      - --can-log=/var/log/vrc/arm-right.candump
      - --tls-cert=/etc/vrc/tls/machinebox.pem
      - --tls-key=/etc/vrc/tls/machinebox.key
      - --tls-ca=/etc/vrc/tls/ca.pem
      - --authz-policy=/etc/vrc/authz/authz-policy.yaml
    volumes:
      - candump:/var/log/vrc
      - ./certs:/etc/vrc/tls:ro
      - ../security:/etc/vrc/authz:ro
