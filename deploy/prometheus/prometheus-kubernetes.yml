# Prometheus inside the cluster without the Prometheus Operator: scrape the pods that carry
# prometheus.io/scrape: "true" (deploy/k8s sets it on every vrc pod), with the job named after
# app.kubernetes.io/name and the pod and namespace labels the dashboards and the HPA's adapter
# rule use. With the operator, the ServiceMonitor in deploy/k8s/base/monitoring.yaml does this.
global:
  scrape_interval: 15s
  evaluation_interval: 15s
rule_files:
  - rules/*.yml   # relative to this file: /etc/prometheus/rules in the containers
scrape_configs:
  - job_name: vrc-pods
    kubernetes_sd_configs:
      - role: pod
        namespaces: {names: [vrc]}
    relabel_configs:
      - source_labels: [__meta_kubernetes_pod_annotation_prometheus_io_scrape]
        action: keep
        regex: "true"
      - source_labels: [__meta_kubernetes_pod_annotation_prometheus_io_path]
        action: replace
        target_label: __metrics_path__
        regex: (.+)
      - source_labels: [__address__, __meta_kubernetes_pod_annotation_prometheus_io_port]
        action: replace
        regex: ([^:]+)(?::\d+)?;(\d+)
        replacement: $1:$2
        target_label: __address__
      - source_labels: [__meta_kubernetes_pod_label_app_kubernetes_io_name]
        target_label: job
      - source_labels: [__meta_kubernetes_namespace]
        target_label: namespace
      - source_labels: [__meta_kubernetes_pod_name]
        target_label: pod
      - source_labels: [__meta_kubernetes_pod_node_name]
        target_label: node
