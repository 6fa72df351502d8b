# Prometheus Operator: scrape every vrc Service's "metrics" port. (Without the operator, the
# pods' prometheus.io/* annotations serve deploy/prometheus/prometheus-kubernetes.yml.)
apiVersion: monitoring.coreos.com/v1
kind: ServiceMonitor
metadata:
  name: vrc
  labels: {app.kubernetes.io/name: vrc, release: prometheus}
spec:
  selector:
    matchExpressions:
      - key: app.kubernetes.io/name
        operator: In
        values: [collisiond, planner, machinebox]
  endpoints:
    - port: metrics
      path: /metrics
      interval: 15s
      # Keep the pod label on every series (the dashboards and the HPA's adapter rule use it).
      relabelings:
        - sourceLabels: [__meta_kubernetes_pod_name]
          targetLabel: pod
        - sourceLabels: [__meta_kubernetes_pod_node_name]
          targetLabel: node
