# A Prometheus image for deploy/compose/run-live.sh: Debian 12's `prometheus` package (2.42) on
# the base made by deploy/image/build.sh, standing in for prom/prometheus (no image registry is
# reachable from this machine). Same interface as the upstream image: the entrypoint is the
# server, the compose file's command is its flags, it runs as nobody and keeps its data in
# /prometheus.
ARG BASE=docker.io/library/debian:bookworm
FROM ${BASE}
ENV DEBIAN_FRONTEND=noninteractive
RUN apt-get update -q && apt-get install -y -q --no-install-recommends prometheus \
    && rm -rf /var/lib/apt/lists/* \
    && mkdir -p /prometheus && chown 65534:65534 /prometheus
USER 65534:65534
WORKDIR /prometheus
EXPOSE 9090
ENTRYPOINT ["/usr/bin/prometheus"]
CMD ["--config.file=/etc/prometheus/prometheus.yml", "--storage.tsdb.path=/prometheus"]
