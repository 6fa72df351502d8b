# Each object carries one mistake that tests/deploy/validate.sh expects the validator to report
# (the validator's self-test: it must reject every one of them). Apart from that mistake each
# object passes every check, so each rejection proves that one check works.
apiVersion: apps/v1
kind: Deployment
metadata: {name: wrong-type}
spec:
  replicas: two
  selector: {matchLabels: {a: b}}
  template:
    metadata: {labels: {a: b}}
    spec:
      securityContext: {runAsNonRoot: true}
      containers:
        - {name: c, image: "vrc:latest", ports: [{containerPort: 50051}], resources: {requests: {cpu: "1", memory: 1Gi}, limits: {cpu: "1", memory: 1Gi}}, readinessProbe: {grpc: {port: 50051}}, livenessProbe: {grpc: {port: 50051}}, securityContext: {allowPrivilegeEscalation: false}}
---
apiVersion: v1
kind: Service
metadata: {name: bad-enum}
spec:
  selector: {a: b}
  ports: [{port: 50051, protocol: TPC}]
---
apiVersion: apps/v1
kind: Deployment
metadata: {name: misspelt-field}
spec:
  selector: {matchLabels: {a: b}}
  template:
    metadata: {labels: {a: b}}
    spec:
      securityContext: {runAsNonRoot: true}
      containers:
        - {name: c, image: "vrc:latest", ports: [{containerPort: 50051}], resources: {requests: {cpu: "1", memory: 1Gi}, limits: {cpu: "1", memory: 1Gi}}, readinesProbe: {grpc: {port: 50051}}, livenessProbe: {grpc: {port: 50051}}, securityContext: {allowPrivilegeEscalation: false}}
---
apiVersion: apps/v1
kind: Deployment
metadata: {name: selector-mismatch}
spec:
  selector: {matchLabels: {a: c}}
  template:
    metadata: {labels: {a: b}}
    spec:
      securityContext: {runAsNonRoot: true}
      containers:
        - {name: c, image: "vrc:latest", ports: [{containerPort: 50051}], resources: {requests: {cpu: "1", memory: 1Gi}, limits: {cpu: "1", memory: 1Gi}}, readinessProbe: {grpc: {port: 50051}}, livenessProbe: {grpc: {port: 50051}}, securityContext: {allowPrivilegeEscalation: false}}
---
apiVersion: autoscaling/v2
kind: HorizontalPodAutoscaler
metadata: {name: missing-required}
spec:
  minReplicas: 1
  maxReplicas: 2
---
apiVersion: monitoring.coreos.com/v1
kind: ServiceMonitor
metadata: {name: crd-wrong-type}
spec:
  selector: {matchLabels: {a: b}}
  endpoints: [{port: 9151, interval: 15s}]
---
apiVersion: example.com/v1
kind: Unknown
metadata: {name: no-schema}
---
apiVersion: cert-manager.io/v1
kind: Certificate
metadata: {name: cert-issuer-not-rendered}
spec:
  secretName: tls-a
  uris: [spiffe://vrc/a]
  issuerRef: {name: nowhere, kind: Issuer}
---
apiVersion: apps/v1
kind: Deployment
metadata: {name: secret-with-subpath}
spec:
  selector: {matchLabels: {a: b}}
  template:
    metadata: {labels: {a: b}}
    spec:
      securityContext: {runAsNonRoot: true}
      volumes: [{name: tls, secret: {secretName: tls-a}}]
      containers:
        - {name: c, image: "vrc:latest", ports: [{containerPort: 50051}], resources: {requests: {cpu: "1", memory: 1Gi}, limits: {cpu: "1", memory: 1Gi}}, readinessProbe: {grpc: {port: 50051}}, livenessProbe: {grpc: {port: 50051}}, securityContext: {allowPrivilegeEscalation: false}, volumeMounts: [{name: tls, mountPath: /etc/vrc/tls/tls.crt, subPath: tls.crt}]}
