# Override used only by deploy/compose/run-live.sh (podman-compose 1.0.3, Debian 12) on top of
# ../docker-compose.yml:
# - collisiond replicas through deploy.replicas: podman-compose 1.0.3 parses `up --scale` but
#   ignores it; it does create deploy.replicas containers, each with the network alias
#   `collisiond`, so the planner's dns:///collisiond:50051 and Prometheus's dns_sd_configs see
#   every replica (aardvark-dns returns one A record per container).
# - Prometheus from the local image built by run-live.sh (live/prometheus.Containerfile:
#   Debian's prometheus package), since prom/prometheus cannot be pulled here.
# Grafana and nginx are not started by the script (no registry; Grafana is not in Debian's
# archive); podman-compose 1.0.3 has no profiles, so the script names the services it starts.
version: "3.8"
services:
  collisiond:
    deploy:
      replicas: ${VRC_COLLISIOND_REPLICAS:-3}
  prometheus:
    image: localhost/vrc-prometheus:debian
