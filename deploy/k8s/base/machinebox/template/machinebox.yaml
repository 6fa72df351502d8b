# machinebox: the daemon beside one robot (the template of every robot's box: ../arm-left and
# ../arm-right name it machinebox-arm-left / -arm-right, label it with their robot and pin it to
# their own node). It must run on the node wired to the arm's CAN bus
# (label that node: kubectl label node NODE vrc.io/robot-cell=cell-1
# vrc.io/machinebox=arm-left, see the robot's kustomization), in the host's network
# namespace (SocketCAN interfaces are per network namespace: can0 lives in the host's), and
# exactly once: two boxes on one bus would fight over the modules, so replicas is 1 and updates
# Recreate (the old box halts the arm on SIGTERM before the new one starts).
apiVersion: apps/v1
kind: Deployment
metadata:
  name: machinebox
  labels: {app.kubernetes.io/name: machinebox, app.kubernetes.io/component: machine}
spec:
  replicas: 1
  strategy: {type: Recreate}
  selector:
    matchLabels: {app.kubernetes.io/name: machinebox}
  template:
    metadata:
      labels: {app.kubernetes.io/name: machinebox, app.kubernetes.io/component: machine}
      annotations:
        prometheus.io/scrape: "true"
        prometheus.io/port: "9153"
        prometheus.io/path: /metrics
    spec:
      automountServiceAccountToken: false
      nodeSelector:
        vrc.io/robot-cell: cell-1
      tolerations:
        # The robot's node may be tainted so that nothing else lands beside the box.
        - {key: vrc.io/robot-cell, operator: Exists, effect: NoSchedule}
      hostNetwork: true
      dnsPolicy: ClusterFirstWithHostNet
      # SIGTERM: controlled halt of the arm (a few cycles), then the server drains.
      terminationGracePeriodSeconds: 20
      securityContext:
        runAsNonRoot: true
        runAsUser: 10001
        runAsGroup: 10001
        seccompProfile: {type: RuntimeDefault}
      containers:
        - name: machinebox
          image: vrc:latest
          imagePullPolicy: IfNotPresent
          command: [machinebox]
          # With hostNetwork the pod IP is the node's IP: bind there (the robot cell's network),
          # never 0.0.0.0, so the box is not reachable on the node's other interfaces.
          env:
            - name: NODE_IP
              valueFrom:
                fieldRef: {fieldPath: status.podIP}
            # The box has no --package-path: the robot's package:// meshes (in the image) are
            # found through ROS_PACKAGE_PATH.
            - name: ROS_PACKAGE_PATH
              value: /opt/vrc/share/vrc/robots
          args:
            - --plaintext  # components/tls (overlay small-tls) turns this into mutual TLS
            - --listen=$(NODE_IP):50053
            - --metrics-listen=$(NODE_IP):9153
            - --can=socketcan:can0
            - --cycle-ms=25
            - --robot=/etc/vrc/robots/powercube6/powercube6.urdf
            - --stall-cycles=4
            - --shutdown-grace-s=5
            # mlockall before the cycle starts (a page fault on the cycle path costs what a missed
            # cycle does), and the cycle thread at SCHED_FIFO 50 (--rt-priority). auto: where the
            # container does not allow locking, the box says so at start, exports
            # vrc_machinebox_memory_locked 0 and runs on; a cell beside a real arm should use
            # --mlock=required (see securityContext below) so that it does not start unlocked.
            - --mlock=auto
          ports:
            - {name: grpc, containerPort: 50053, protocol: TCP}
            - {name: metrics, containerPort: 9153, protocol: TCP}
          resources:
            # Guaranteed QoS (requests == limits): the cycle thread must not be throttled.
            requests: {cpu: "1", memory: 256Mi}
            limits: {cpu: "1", memory: 256Mi}
          startupProbe:
            grpc: {port: 50053}
            periodSeconds: 2
            failureThreshold: 30
          readinessProbe:
            grpc: {port: 50053}
            periodSeconds: 5
          livenessProbe:
            grpc: {port: 50053}
            periodSeconds: 10
            failureThreshold: 3
          securityContext:
            # A CAN_RAW socket needs no capability; configuring can0 (bitrate, up) needs
            # CAP_NET_ADMIN and is done on the host (systemd-networkd), not by the box.
            # Memory locking and SCHED_FIFO: Kubernetes sets no RLIMIT_MEMLOCK or RLIMIT_RTPRIO,
            # and capabilities.add does not reach a non-root process (no ambient capabilities),
            # so as user 10001 the box locks only when the runtime gives containers an unlimited
            # RLIMIT_MEMLOCK (containerd's systemd unit: LimitMEMLOCK=infinity), and runs with
            # normal scheduling (vrc_machinebox_memory_locked and vrc_machinebox_cycle_realtime
            # say which). For both on a real cell, patch this container in the cell's overlay to
            # run as root with only these two capabilities, and --mlock=required:
            #   securityContext: {runAsNonRoot: false, runAsUser: 0,
            #                     capabilities: {drop: [ALL], add: [IPC_LOCK, SYS_NICE]}}
            allowPrivilegeEscalation: false
            readOnlyRootFilesystem: true
            capabilities: {drop: [ALL]}
          volumeMounts:
            - {name: robot, mountPath: /etc/vrc/robots/powercube6, readOnly: true}
      volumes:
        - name: robot
          configMap: {name: vrc-robot}
---
apiVersion: v1
kind: Service
metadata:
  name: machinebox
  labels: {app.kubernetes.io/name: machinebox, app.kubernetes.io/component: machine}
spec:
  type: ClusterIP
  selector: {app.kubernetes.io/name: machinebox}
  ports:
    - {name: grpc, port: 50053, targetPort: 50053, protocol: TCP, appProtocol: grpc}
    - {name: metrics, port: 9153, targetPort: 9153, protocol: TCP}
---
# Only the planner, the hmi and Prometheus may talk to the box. NOTE: most network plugins do
# not apply NetworkPolicy to hostNetwork pods (see deploy/README.md for what protects it then).
apiVersion: networking.k8s.io/v1
kind: NetworkPolicy
metadata:
  name: machinebox
  labels: {app.kubernetes.io/name: machinebox}
spec:
  podSelector:
    matchLabels: {app.kubernetes.io/name: machinebox}
  policyTypes: [Ingress]
  ingress:
    - from:
        - podSelector:
            matchLabels: {app.kubernetes.io/name: planner}
        - podSelector:
            matchLabels: {app.kubernetes.io/name: hmi}
      ports:
        - {port: 50053, protocol: TCP}
    - from:
        - namespaceSelector:
            matchLabels: {kubernetes.io/metadata.name: monitoring}
          podSelector:
            matchLabels: {app.kubernetes.io/name: prometheus}
      ports:
        - {port: 9153, protocol: TCP}
