# vrc with compose: collisiond replicas behind DNS serving every robot (--robot none), a planner
# for two robots (robots.yaml) balancing across them, one machine box per robot on its own
# virtual bus, Prometheus and Grafana; an nginx gRPC front in the "front" profile.
#   docker compose up -d --scale collisiond=4          (or docker-compose / podman-compose)
#   docker compose --profile front up -d               (adds nginx on :8080 in front of the planner)
# Image: vrc:latest (every binary on PATH, bundled data in /opt/vrc/share/vrc), built by
# deploy/image/build.sh; deploy/compose/run-live.sh runs this stack for real with podman-compose
# (plus live/compose.live.yml: replicas, a local Prometheus image).
# No container_name and no host ports on collisiond, so it scales.
version: "3.8"

x-vrc: &vrc
  image: vrc:latest
  restart: on-failure
  user: "10001:10001"
  read_only: true
  security_opt: ["no-new-privileges:true"]
  cap_drop: [ALL]

services:
  collisiond:
    <<: *vrc
    command:
      - collisiond
      - --plaintext  # compose.tls.yml: mutual TLS
      - --listen=0.0.0.0:50051
      - --metrics-listen=0.0.0.0:9151
      - --threads=1
      # One pool for every robot: no robot preloaded, the planner sends each robot's model.
      - --robot=none
      - --model-cache-mib=64
    expose: ["50051", "9151"]
    stop_grace_period: 10s

  planner:
    <<: *vrc
    # Until every listed pod answers GetModelInfo the planner refuses to start (exit 1);
    # restart: on-failure retries until the pods are up.
    command:
      - planner
      - --plaintext  # compose.tls.yml: mutual TLS
      - --listen=0.0.0.0:50052
      - --metrics-listen=0.0.0.0:9152
      # Two robots (robots.yaml, mounted), each with its own box; one pool of pods for both.
      - --robots=/etc/vrc/robots/robots.yaml
      - --scene=/opt/vrc/share/vrc/scenes/pick-place.yaml
      - --collision=batch
      - --collision-target=dns:///collisiond:50051
    volumes:
      - ./robots.yaml:/etc/vrc/robots/robots.yaml:ro
    depends_on: [collisiond, machinebox-arm-left, machinebox-arm-right]
    ports: ["127.0.0.1:50052:50052"]
    stop_grace_period: 25s

  # The box of robot arm_left (robots.yaml), on its own virtual bus.
  machinebox-arm-left: &machinebox
    <<: *vrc
    command:
      - machinebox
      - --plaintext  # compose.tls.yml: mutual TLS
      - --listen=0.0.0.0:50053
      - --metrics-listen=0.0.0.0:9153
      - --can=virtual
      - --can-log=/var/log/vrc/arm-left.candump
    volumes:
      - candump:/var/log/vrc
    ports: ["127.0.0.1:50053:50053"]
    # The 25 ms cycle must not starve while planner and pods saturate the cores (the arm's
    # modules fault after 100 ms without a watchdog frame): 4x the default CPU weight.
    cpu_shares: 4096
    # mlockall (--mlock=auto, the default) and the cycle thread at SCHED_FIFO 50 (--rt-priority)
    # need, for the image's user 10001, an unlimited RLIMIT_MEMLOCK and an RLIMIT_RTPRIO of at
    # least 50 (no capability: cap_add IPC_LOCK/SYS_NICE would not reach a non-root process).
    # Without them the box runs on unlocked / normal and says so (vrc_machinebox_memory_locked,
    # vrc_machinebox_cycle_realtime); --mlock=required refuses to start unlocked.
    ulimits:
      memlock: -1
      rtprio: 50
    stop_grace_period: 15s

  # The box of robot arm_right: the same, its own bus and log, published on 50054.
  machinebox-arm-right:
    <<: *machinebox
    command:
      - machinebox
      - --plaintext  # compose.tls.yml: mutual TLS
      - --listen=0.0.0.0:50053
      - --metrics-listen=0.0.0.0:9153
      - --can=virtual
      - --can-log=/var/log/vrc/arm-right.candump
    ports: ["127.0.0.1:50054:50053"]

  prometheus:
    image: prom/prometheus:v2.53.0
    command:
      - --config.file=/etc/prometheus/prometheus.yml
      - --storage.tsdb.path=/prometheus
      - --storage.tsdb.retention.time=2d
    volumes:
      - ../prometheus:/etc/prometheus:ro
      - prometheus:/prometheus
    ports: ["127.0.0.1:9090:9090"]
    depends_on: [collisiond, planner, machinebox-arm-left, machinebox-arm-right]
    restart: on-failure

  grafana:
    image: grafana/grafana:11.1.0
    environment:
      GF_AUTH_ANONYMOUS_ENABLED: "true"
      GF_AUTH_ANONYMOUS_ORG_ROLE: Viewer
      GF_DASHBOARDS_DEFAULT_HOME_DASHBOARD_PATH: /var/lib/grafana/dashboards/vrc-overview.json
    volumes:
      - ../grafana/provisioning:/etc/grafana/provisioning:ro
      - ../grafana/dashboards:/var/lib/grafana/dashboards:ro
      - grafana:/var/lib/grafana
    ports: ["127.0.0.1:3000:3000"]
    depends_on: [prometheus]
    restart: on-failure

  nginx:
    image: nginx:1.27
    profiles: [front]
    volumes:
      - ./nginx/nginx.conf:/etc/nginx/nginx.conf:ro
    ports: ["127.0.0.1:8080:8080"]
    depends_on: [planner]
    restart: on-failure

volumes:
  candump: {}
  prometheus: {}
  grafana: {}
