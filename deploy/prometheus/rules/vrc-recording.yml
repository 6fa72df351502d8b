# Recording rules for vrc: the series the dashboards and alerts read. `job` is the service
# (collisiond, planner, machinebox); `instance`/`pod` the replica.
groups:
  - name: vrc-collisiond
    interval: 15s
    rules:
      # CD queries (configurations checked) per second, per pod and in total.
      - record: instance:vrc_collisiond_configurations:rate1m
        expr: sum by (job, instance) (rate(vrc_collisiond_configurations_total[1m]))
      - record: job:vrc_collisiond_configurations:rate1m
        expr: sum by (job) (rate(vrc_collisiond_configurations_total[1m]))
      - record: job:vrc_collisiond_queries:rate1m
        expr: sum by (job, method) (rate(vrc_collisiond_queries_total[1m]))
      - record: job:vrc_collisiond_errors:rate1m
        expr: sum by (job, method, code) (rate(vrc_collisiond_errors_total[1m]))
      # Handler latency quantiles over all pods, per method.
      - record: job_method:vrc_collisiond_query_latency_seconds:p50
        expr: histogram_quantile(0.5, sum by (job, method, le) (rate(vrc_collisiond_query_latency_seconds_bucket[5m])))
      - record: job_method:vrc_collisiond_query_latency_seconds:p99
        expr: histogram_quantile(0.99, sum by (job, method, le) (rate(vrc_collisiond_query_latency_seconds_bucket[5m])))
      - record: job:vrc_collisiond_batch_size_configurations:mean5m
        expr: >
          sum by (job) (rate(vrc_collisiond_batch_size_configurations_sum[5m]))
          / sum by (job) (rate(vrc_collisiond_batch_size_configurations_count[5m]))
      - record: job:vrc_collisiond_pods_up:count
        expr: count by (job) (up{job="collisiond"} == 1)
  - name: vrc-planner
    interval: 15s
    rules:
      - record: job_type_result:vrc_planner_plans:rate5m
        expr: sum by (job, type, result) (rate(vrc_planner_plans_total[5m]))
      - record: job_type_result:vrc_planner_planning_duration_seconds:p50
        expr: histogram_quantile(0.5, sum by (job, type, result, le) (rate(vrc_planner_planning_duration_seconds_bucket[5m])))
      - record: job_type_result:vrc_planner_planning_duration_seconds:p99
        expr: histogram_quantile(0.99, sum by (job, type, result, le) (rate(vrc_planner_planning_duration_seconds_bucket[5m])))
  - name: vrc-machinebox
    interval: 15s
    rules:
      - record: instance:vrc_machinebox_missed_cycles:rate5m
        expr: sum by (job, instance) (rate(vrc_machinebox_missed_cycles_total[5m]))
      - record: instance:vrc_machinebox_cycle_jitter_seconds:p99
        expr: histogram_quantile(0.99, sum by (job, instance, le) (rate(vrc_machinebox_cycle_jitter_seconds_bucket[5m])))
      - record: instance:vrc_machinebox_setpoint_transport_latency_seconds:p99
        expr: histogram_quantile(0.99, sum by (job, instance, le) (rate(vrc_machinebox_setpoint_transport_latency_seconds_bucket[5m])))
      - record: instance:vrc_machinebox_setpoint_queueing_latency_seconds:p99
        expr: histogram_quantile(0.99, sum by (job, instance, le) (rate(vrc_machinebox_setpoint_queueing_latency_seconds_bucket[5m])))
