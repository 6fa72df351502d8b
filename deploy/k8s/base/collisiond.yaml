# collisiond: stateless collision pods. Any pod answers any request (scenes are cached by
# content hash), so the planner balances per request across all of them: the Service is
# HEADLESS (clusterIP: None) and the planner dials dns:///collisiond.vrc.svc.cluster.local:50051
# with round_robin, re-resolving when a connection ages out (30 s), so new pods get traffic.
apiVersion: apps/v1
kind: Deployment
metadata:
  name: collisiond
  labels: {app.kubernetes.io/name: collisiond, app.kubernetes.io/component: collision}
spec:
  replicas: 2
  selector:
    matchLabels: {app.kubernetes.io/name: collisiond}
  strategy:
    type: RollingUpdate
    rollingUpdate: {maxSurge: 1, maxUnavailable: 0}
  template:
    metadata:
      labels: {app.kubernetes.io/name: collisiond, app.kubernetes.io/component: collision}
      annotations:
        prometheus.io/scrape: "true"
        prometheus.io/port: "9151"
        prometheus.io/path: /metrics
    spec:
      automountServiceAccountToken: false
      # SIGTERM: NOT_SERVING, in-flight calls get --shutdown-grace-s, then exit 0.
      terminationGracePeriodSeconds: 15
      securityContext:
        runAsNonRoot: true
        runAsUser: 10001
        runAsGroup: 10001
        seccompProfile: {type: RuntimeDefault}
      topologySpreadConstraints:
        - maxSkew: 1
          topologyKey: kubernetes.io/hostname
          whenUnsatisfiable: ScheduleAnyway
          labelSelector:
            matchLabels: {app.kubernetes.io/name: collisiond}
      containers:
        - name: collisiond
          image: vrc:latest
          imagePullPolicy: IfNotPresent
          command: [collisiond]
          args:
            - --plaintext  # components/tls (overlay small-tls) turns this into mutual TLS
            - --listen=0.0.0.0:50051
            - --metrics-listen=0.0.0.0:9151
            # One worker per requested core: more would only queue inside the pod.
            - --threads=1
            # One pool for every robot: no robot preloaded, no robot files in the pod. The planner
            # sends each robot's model (URDF, meshes, limits: the bytes its hash covers) the first
            # time a pod answers NOT_FOUND for its hash; the pod keeps it in a cache bounded here
            # (package bytes, least recently used out; vrc_collisiond_model_cache_* metrics).
            - --robot=none
            - --model-cache-mib=64
            - --shutdown-grace-s=5
          ports:
            - {name: grpc, containerPort: 50051, protocol: TCP}
            - {name: metrics, containerPort: 9151, protocol: TCP}
          resources:
            requests: {cpu: "1", memory: 256Mi}
            limits: {cpu: "1", memory: 512Mi}
          # grpc.health.v1: SERVING once listening (no robot to build), NOT_SERVING on SIGTERM.
          startupProbe:
            grpc: {port: 50051}
            periodSeconds: 2
            failureThreshold: 30
          readinessProbe:
            grpc: {port: 50051}
            periodSeconds: 5
            failureThreshold: 2
          livenessProbe:
            grpc: {port: 50051}
            periodSeconds: 10
            failureThreshold: 3
          securityContext:
            allowPrivilegeEscalation: false
            readOnlyRootFilesystem: true
            capabilities: {drop: [ALL]}
          # Nothing mounted (overlays add theirs: components/tls its certificate).
          volumeMounts: []
      volumes: []
---
apiVersion: v1
kind: Service
metadata:
  name: collisiond
  labels: {app.kubernetes.io/name: collisiond, app.kubernetes.io/component: collision}
spec:
  clusterIP: None   # headless: DNS returns every ready pod, the client balances
  selector: {app.kubernetes.io/name: collisiond}
  ports:
    - {name: grpc, port: 50051, targetPort: grpc, protocol: TCP, appProtocol: grpc}
    - {name: metrics, port: 9151, targetPort: metrics, protocol: TCP}
---
apiVersion: policy/v1
kind: PodDisruptionBudget
metadata:
  name: collisiond
  labels: {app.kubernetes.io/name: collisiond}
spec:
  # A drain may take pods away one at a time only; a planner retries a lost call on another.
  maxUnavailable: 1
  selector:
    matchLabels: {app.kubernetes.io/name: collisiond}
---
apiVersion: autoscaling/v2
kind: HorizontalPodAutoscaler
metadata:
  name: collisiond
  labels: {app.kubernetes.io/name: collisiond}
spec:
  scaleTargetRef: {apiVersion: apps/v1, kind: Deployment, name: collisiond}
  minReplicas: 2
  maxReplicas: 8
  metrics:
    - type: Resource
      resource:
        name: cpu
        target: {type: Utilization, averageUtilization: 70}
    # From prometheus-adapter (rule in the vrc-prometheus-adapter-rules ConfigMap): CD queries
    # per second per pod. A whole-robot check costs 6-20 us, so one core does ~50-100k a second.
    - type: Pods
      pods:
        metric: {name: vrc_collisiond_configurations_per_second}
        target: {type: AverageValue, averageValue: "40k"}
  behavior:
    scaleUp:
      stabilizationWindowSeconds: 0
      policies: [{type: Pods, value: 4, periodSeconds: 30}]
    scaleDown:
      stabilizationWindowSeconds: 300
      policies: [{type: Pods, value: 1, periodSeconds: 60}]
