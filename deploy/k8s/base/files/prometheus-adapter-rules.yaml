# prometheus-adapter (custom.metrics.k8s.io) rules for vrc. The series come from Prometheus's
# Kubernetes pod discovery (the prometheus.io/* annotations or the ServiceMonitor), which labels
# each series with namespace and pod.
rules:
  # vrc_collisiond_configurations_total (CD queries answered) -> per pod, per second:
  # custom metric "vrc_collisiond_configurations_per_second" on pods.
  - seriesQuery: 'vrc_collisiond_configurations_total{namespace!="",pod!=""}'
    resources:
      overrides:
        namespace: {resource: namespace}
        pod: {resource: pod}
    name:
      matches: "^(.*)_total$"
      as: "${1}_per_second"
    metricsQuery: 'sum(rate(<<.Series>>{<<.LabelMatchers>>}[1m])) by (<<.GroupBy>>)'
  # vrc_collisiond_in_flight_requests: calls being handled (a queue building up).
  - seriesQuery: 'vrc_collisiond_in_flight_requests{namespace!="",pod!=""}'
    resources:
      overrides:
        namespace: {resource: namespace}
        pod: {resource: pod}
    name:
      matches: "^(.*)$"
      as: "${1}"
    metricsQuery: 'sum(avg_over_time(<<.Series>>{<<.LabelMatchers>>}[1m])) by (<<.GroupBy>>)'
