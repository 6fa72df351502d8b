# Prometheus for the compose stack (deploy/compose): every collisiond replica is found by DNS
# (compose's resolver returns one A record per container of a scaled service).
global:
  scrape_interval: 5s
  evaluation_interval: 15s
rule_files:
  - rules/*.yml   # relative to this file: /etc/prometheus/rules in the containers
scrape_configs:
  - job_name: collisiond
    dns_sd_configs:
      - names: [collisiond]
        type: A
        port: 9151
        refresh_interval: 10s
  - job_name: planner
    static_configs:
      - targets: ["planner:9152"]
  - job_name: machinebox
    static_configs:
      # One box per robot (compose: machinebox-arm-left/-right); the robot label names it.
      - targets: ["machinebox-arm-left:9153"]
        labels: {robot: arm_left}
      - targets: ["machinebox-arm-right:9153"]
        labels: {robot: arm_right}
  - job_name: prometheus
    static_configs:
      - targets: ["localhost:9090"]
