# Mutual TLS for every vrc service (the README's Security section): cert-manager
# makes a CA and one certificate per identity, each pod mounts its own Secret whole (no subPath:
# the kubelet swaps the mounted directory when cert-manager renews, and the servers pick the new
# files up within --tls-reload-s, no restart), and serves:
#   - its gRPC port with mutual TLS (--tls-cert/--tls-key/--tls-ca) and the authorization policy
#     (ConfigMap vrc-authz, the file of deploy/security/authz-policy.yaml);
#   - grpc.health.v1 alone on a plaintext port (--health-listen), for the kubelet's gRPC probes,
#     which present no client certificate; no other method is registered there.
# A Component: add it to any overlay (overlays/small-tls is small + this).
# Needs cert-manager (v1.x) in the cluster.
apiVersion: kustomize.config.k8s.io/v1alpha1
kind: Component
resources:
  - certificates.yaml
configMapGenerator:
  # A copy of deploy/security/authz-policy.yaml (kustomize reads no file outside this
  # directory); tests/deploy/validate.sh checks that they are equal.
  - name: vrc-authz
    files:
      - authz-policy.yaml=files/authz-policy.yaml
patches:
  - target: {kind: Deployment, name: collisiond}
    patch: |-
      # The base's first argument is --plaintext: it must be, and it becomes the certificate.
      - {op: test, path: /spec/template/spec/containers/0/args/0, value: --plaintext}
      - {op: replace, path: /spec/template/spec/containers/0/args/0, value: --tls-cert=/etc/vrc/tls/tls.crt}
      - {op: add, path: /spec/template/spec/containers/0/args/-, value: --tls-key=/etc/vrc/tls/tls.key}
      - {op: add, path: /spec/template/spec/containers/0/args/-, value: --tls-ca=/etc/vrc/tls/ca.crt}
      - {op: add, path: /spec/template/spec/containers/0/args/-, value: --authz-policy=/etc/vrc/authz/authz-policy.yaml}
      - {op: add, path: /spec/template/spec/containers/0/args/-, value: "--health-listen=0.0.0.0:50151"}
      - {op: add, path: /spec/template/spec/containers/0/ports/-, value: {name: health, containerPort: 50151, protocol: TCP}}
      - {op: test, path: /spec/template/spec/containers/0/startupProbe/grpc/port, value: 50051}
      - {op: replace, path: /spec/template/spec/containers/0/startupProbe/grpc/port, value: 50151}
      - {op: test, path: /spec/template/spec/containers/0/readinessProbe/grpc/port, value: 50051}
      - {op: replace, path: /spec/template/spec/containers/0/readinessProbe/grpc/port, value: 50151}
      - {op: test, path: /spec/template/spec/containers/0/livenessProbe/grpc/port, value: 50051}
      - {op: replace, path: /spec/template/spec/containers/0/livenessProbe/grpc/port, value: 50151}
      - {op: add, path: /spec/template/spec/containers/0/volumeMounts/-, value: {name: tls, mountPath: /etc/vrc/tls, readOnly: true}}
      - {op: add, path: /spec/template/spec/containers/0/volumeMounts/-, value: {name: authz, mountPath: /etc/vrc/authz, readOnly: true}}
      - {op: add, path: /spec/template/spec/volumes/-, value: {name: tls, secret: {secretName: vrc-tls-collisiond}}}
      - {op: add, path: /spec/template/spec/volumes/-, value: {name: authz, configMap: {name: vrc-authz}}}
  - target: {kind: Deployment, name: planner}
    patch: |-
      # The base's first argument is --plaintext: it must be, and it becomes the certificate.
      - {op: test, path: /spec/template/spec/containers/0/args/0, value: --plaintext}
      - {op: replace, path: /spec/template/spec/containers/0/args/0, value: --tls-cert=/etc/vrc/tls/tls.crt}
      - {op: add, path: /spec/template/spec/containers/0/args/-, value: --tls-key=/etc/vrc/tls/tls.key}
      - {op: add, path: /spec/template/spec/containers/0/args/-, value: --tls-ca=/etc/vrc/tls/ca.crt}
      - {op: add, path: /spec/template/spec/containers/0/args/-, value: --authz-policy=/etc/vrc/authz/authz-policy.yaml}
      - {op: add, path: /spec/template/spec/containers/0/args/-, value: "--health-listen=0.0.0.0:50152"}
      - {op: add, path: /spec/template/spec/containers/0/ports/-, value: {name: health, containerPort: 50152, protocol: TCP}}
      - {op: test, path: /spec/template/spec/containers/0/startupProbe/grpc/port, value: 50052}
      - {op: replace, path: /spec/template/spec/containers/0/startupProbe/grpc/port, value: 50152}
      - {op: test, path: /spec/template/spec/containers/0/readinessProbe/grpc/port, value: 50052}
      - {op: replace, path: /spec/template/spec/containers/0/readinessProbe/grpc/port, value: 50152}
      - {op: test, path: /spec/template/spec/containers/0/livenessProbe/grpc/port, value: 50052}
      - {op: replace, path: /spec/template/spec/containers/0/livenessProbe/grpc/port, value: 50152}
      - {op: add, path: /spec/template/spec/containers/0/volumeMounts/-, value: {name: tls, mountPath: /etc/vrc/tls, readOnly: true}}
      - {op: add, path: /spec/template/spec/containers/0/volumeMounts/-, value: {name: authz, mountPath: /etc/vrc/authz, readOnly: true}}
      - {op: add, path: /spec/template/spec/volumes/-, value: {name: tls, secret: {secretName: vrc-tls-planner}}}
      - {op: add, path: /spec/template/spec/volumes/-, value: {name: authz, configMap: {name: vrc-authz}}}
  # Every robot's box (machinebox-arm-left, machinebox-arm-right): the same flags; each mounts its
  # own Certificate (the patches below).
  - target: {kind: Deployment, name: machinebox-.*}
    patch: |-
      # The base's first argument is --plaintext: it must be, and it becomes the certificate.
      - {op: test, path: /spec/template/spec/containers/0/args/0, value: --plaintext}
      - {op: replace, path: /spec/template/spec/containers/0/args/0, value: --tls-cert=/etc/vrc/tls/tls.crt}
      - {op: add, path: /spec/template/spec/containers/0/args/-, value: --tls-key=/etc/vrc/tls/tls.key}
      - {op: add, path: /spec/template/spec/containers/0/args/-, value: --tls-ca=/etc/vrc/tls/ca.crt}
      - {op: add, path: /spec/template/spec/containers/0/args/-, value: --authz-policy=/etc/vrc/authz/authz-policy.yaml}
      - {op: add, path: /spec/template/spec/containers/0/args/-, value: "--health-listen=$(NODE_IP):50153"}
      - {op: add, path: /spec/template/spec/containers/0/ports/-, value: {name: health, containerPort: 50153, protocol: TCP}}
      - {op: test, path: /spec/template/spec/containers/0/startupProbe/grpc/port, value: 50053}
      - {op: replace, path: /spec/template/spec/containers/0/startupProbe/grpc/port, value: 50153}
      - {op: test, path: /spec/template/spec/containers/0/readinessProbe/grpc/port, value: 50053}
      - {op: replace, path: /spec/template/spec/containers/0/readinessProbe/grpc/port, value: 50153}
      - {op: test, path: /spec/template/spec/containers/0/livenessProbe/grpc/port, value: 50053}
      - {op: replace, path: /spec/template/spec/containers/0/livenessProbe/grpc/port, value: 50153}
      - {op: add, path: /spec/template/spec/containers/0/volumeMounts/-, value: {name: tls, mountPath: /etc/vrc/tls, readOnly: true}}
      - {op: add, path: /spec/template/spec/containers/0/volumeMounts/-, value: {name: authz, mountPath: /etc/vrc/authz, readOnly: true}}
      - {op: add, path: /spec/template/spec/volumes/-, value: {name: authz, configMap: {name: vrc-authz}}}
  - target: {kind: Deployment, name: machinebox-arm-left}
    patch: |-
      - {op: add, path: /spec/template/spec/volumes/-, value: {name: tls, secret: {secretName: vrc-tls-machinebox-arm-left}}}
  - target: {kind: Deployment, name: machinebox-arm-right}
    patch: |-
      - {op: add, path: /spec/template/spec/volumes/-, value: {name: tls, secret: {secretName: vrc-tls-machinebox-arm-right}}}
