# The CA and the identities (SPIFFE-style URI SANs, the names deploy/security/authz-policy.yaml
# gives roles; scripts/make-certs.sh makes the same set outside a cluster). A self-signed Issuer
# makes the CA; the CA Issuer signs the rest. Each Secret holds tls.crt, tls.key and ca.crt.
apiVersion: cert-manager.io/v1
kind: Issuer
metadata:
  name: vrc-selfsigned
spec:
  selfSigned: {}
---
apiVersion: cert-manager.io/v1
kind: Certificate
metadata:
  name: vrc-ca
spec:
  isCA: true
  commonName: vrc CA
  secretName: vrc-ca
  duration: 87600h     # 10 years; the leaves below rotate often
  privateKey: {algorithm: ECDSA, size: 256}
  issuerRef: {name: vrc-selfsigned, kind: Issuer}
---
apiVersion: cert-manager.io/v1
kind: Issuer
metadata:
  name: vrc-ca
spec:
  ca: {secretName: vrc-ca}
---
# the pods (server)
apiVersion: cert-manager.io/v1
kind: Certificate
metadata:
  name: vrc-tls-collisiond
spec:
  secretName: vrc-tls-collisiond
  uris: [spiffe://vrc/collisiond]
  dnsNames: [collisiond, collisiond.vrc.svc, collisiond.vrc.svc.cluster.local]
  usages: [server auth, client auth, digital signature]
  duration: 2160h      # 90 days, renewed 30 days before
  renewBefore: 720h
  privateKey: {algorithm: ECDSA, size: 256, rotationPolicy: Always}
  issuerRef: {name: vrc-ca, kind: Issuer}
---
# the planner (server, and client of the pods and the box)
apiVersion: cert-manager.io/v1
kind: Certificate
metadata:
  name: vrc-tls-planner
spec:
  secretName: vrc-tls-planner
  uris: [spiffe://vrc/planner]
  dnsNames: [planner, planner.vrc.svc, planner.vrc.svc.cluster.local, localhost]
  ipAddresses: [127.0.0.1]   # kubectl port-forward, then hmi --planner 127.0.0.1:50052
  usages: [server auth, client auth, digital signature]
  duration: 2160h      # 90 days, renewed 30 days before
  renewBefore: 720h
  privateKey: {algorithm: ECDSA, size: 256, rotationPolicy: Always}
  issuerRef: {name: vrc-ca, kind: Issuer}
---
# the machine boxes (servers), one certificate each: the same identity spiffe://vrc/machinebox
# (the policy's role), but each box's DNS names only its own Service, so that one box's key
# cannot answer for the other arm's box.
apiVersion: cert-manager.io/v1
kind: Certificate
metadata:
  name: vrc-tls-machinebox-arm-left
spec:
  secretName: vrc-tls-machinebox-arm-left
  uris: [spiffe://vrc/machinebox]
  dnsNames: [machinebox-arm-left, machinebox-arm-left.vrc.svc, machinebox-arm-left.vrc.svc.cluster.local]
  usages: [server auth, client auth, digital signature]
  duration: 2160h      # 90 days, renewed 30 days before
  renewBefore: 720h
  privateKey: {algorithm: ECDSA, size: 256, rotationPolicy: Always}
  issuerRef: {name: vrc-ca, kind: Issuer}
---
apiVersion: cert-manager.io/v1
kind: Certificate
metadata:
  name: vrc-tls-machinebox-arm-right
spec:
  secretName: vrc-tls-machinebox-arm-right
  uris: [spiffe://vrc/machinebox]
  dnsNames: [machinebox-arm-right, machinebox-arm-right.vrc.svc, machinebox-arm-right.vrc.svc.cluster.local]
  usages: [server auth, client auth, digital signature]
  duration: 2160h      # 90 days, renewed 30 days before
  renewBefore: 720h
  privateKey: {algorithm: ECDSA, size: 256, rotationPolicy: Always}
  issuerRef: {name: vrc-ca, kind: Issuer}
---
# an operator's hmi (client: plans and executes)
apiVersion: cert-manager.io/v1
kind: Certificate
metadata:
  name: vrc-tls-operator
spec:
  secretName: vrc-tls-operator
  uris: [spiffe://vrc/operator]
  usages: [client auth, digital signature]
  duration: 2160h      # 90 days, renewed 30 days before
  renewBefore: 720h
  privateKey: {algorithm: ECDSA, size: 256, rotationPolicy: Always}
  issuerRef: {name: vrc-ca, kind: Issuer}
---
# a viewer's hmi (client: reads and plans, never moves)
apiVersion: cert-manager.io/v1
kind: Certificate
metadata:
  name: vrc-tls-viewer
spec:
  secretName: vrc-tls-viewer
  uris: [spiffe://vrc/viewer]
  usages: [client auth, digital signature]
  duration: 2160h      # 90 days, renewed 30 days before
  renewBefore: 720h
  privateKey: {algorithm: ECDSA, size: 256, rotationPolicy: Always}
  issuerRef: {name: vrc-ca, kind: Issuer}
