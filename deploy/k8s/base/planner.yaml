# planner: plans every planning type; its collision checks go to the collisiond pods with the
# batch variant (a whole RRT expansion step per CheckStream message), balanced per request by
# round_robin over the headless Service's DNS records. It plans for every robot of its list
# (--robots, ConfigMap vrc-robots: arm_left and arm_right); the pods hold no robot until the
# planner sends them one (by hash, inline on NOT_FOUND). A request may ask for its plan to be
# executed on its robot's machine box (the list names each box by its Service).
apiVersion: apps/v1
kind: Deployment
metadata:
  name: planner
  labels: {app.kubernetes.io/name: planner, app.kubernetes.io/component: planning}
spec:
  replicas: 1
  selector:
    matchLabels: {app.kubernetes.io/name: planner}
  template:
    metadata:
      labels: {app.kubernetes.io/name: planner, app.kubernetes.io/component: planning}
      annotations:
        prometheus.io/scrape: "true"
        prometheus.io/port: "9152"
        prometheus.io/path: /metrics
    spec:
      automountServiceAccountToken: false
      terminationGracePeriodSeconds: 30
      securityContext:
        runAsNonRoot: true
        runAsUser: 10001
        runAsGroup: 10001
        seccompProfile: {type: RuntimeDefault}
      containers:
        - name: planner
          image: vrc:latest
          imagePullPolicy: IfNotPresent
          command: [planner]
          args:
            - --plaintext  # components/tls (overlay small-tls) turns this into mutual TLS
            - --listen=0.0.0.0:50052
            - --metrics-listen=0.0.0.0:9152
            # Every robot it plans for, each with its machine box (ConfigMap vrc-robots); a request
            # names its robot (robot_name, hmi --robot-name). All robots' checks go to one pool.
            - --robots=/etc/vrc/robots/robots.yaml
            - --scene=/etc/vrc/scenes/pick-place.yaml
            - --collision=batch
            - --collision-target=dns:///collisiond.vrc.svc.cluster.local:50051
            - --shutdown-grace-s=20
          ports:
            - {name: grpc, containerPort: 50052, protocol: TCP}
            - {name: metrics, containerPort: 9152, protocol: TCP}
          resources:
            requests: {cpu: "1", memory: 512Mi}
            limits: {cpu: "2", memory: 1Gi}
          startupProbe:
            grpc: {port: 50052}
            periodSeconds: 2
            failureThreshold: 60
          readinessProbe:
            grpc: {port: 50052}
            periodSeconds: 5
          livenessProbe:
            grpc: {port: 50052}
            periodSeconds: 10
            failureThreshold: 3
          securityContext:
            allowPrivilegeEscalation: false
            readOnlyRootFilesystem: true
            capabilities: {drop: [ALL]}
          volumeMounts:
            - {name: robots, mountPath: /etc/vrc/robots, readOnly: true}
            - {name: scene, mountPath: /etc/vrc/scenes, readOnly: true}
      volumes:
        # One directory: the list and the robot files it names relative to itself.
        - name: robots
          projected:
            sources:
              - configMap:
                  name: vrc-robots
                  items: [{key: robots.yaml, path: robots.yaml}]
              - configMap:
                  name: vrc-robot
                  items:
                    - {key: powercube6.urdf, path: powercube6/powercube6.urdf}
                    - {key: joint_limits.yaml, path: powercube6/joint_limits.yaml}
        - name: scene
          configMap:
            name: vrc-scene
            items: [{key: pick-place.yaml, path: pick-place.yaml}]
---
apiVersion: v1
kind: Service
metadata:
  name: planner
  labels: {app.kubernetes.io/name: planner, app.kubernetes.io/component: planning}
spec:
  type: ClusterIP
  selector: {app.kubernetes.io/name: planner}
  ports:
    - {name: grpc, port: 50052, targetPort: grpc, protocol: TCP, appProtocol: grpc}
    - {name: metrics, port: 9152, targetPort: metrics, protocol: TCP}
