# promtool test rules deploy/prometheus/tests/vrc-rules-test.yml
rule_files:
  - ../rules/vrc-recording.yml
  - ../rules/vrc-alerts.yml
evaluation_interval: 15s
tests:
  # Two pods: per-pod and total CD query rates; a slow CheckStream p99 fires the objective alert.
  - interval: 15s
    input_series:
      - series: 'vrc_collisiond_configurations_total{job="collisiond",instance="a:9151",method="CheckStream"}'
        values: '0+1500x80'      # 100/s
      - series: 'vrc_collisiond_configurations_total{job="collisiond",instance="b:9151",method="CheckStream"}'
        values: '0+3000x80'      # 200/s
      # All CheckStream messages of pod a take 10-20 ms: p99 well above 5 ms.
      - series: 'vrc_collisiond_query_latency_seconds_bucket{job="collisiond",instance="a:9151",method="CheckStream",le="0.01"}'
        values: '0x80'
      - series: 'vrc_collisiond_query_latency_seconds_bucket{job="collisiond",instance="a:9151",method="CheckStream",le="0.02"}'
        values: '0+10x80'
      - series: 'vrc_collisiond_query_latency_seconds_bucket{job="collisiond",instance="a:9151",method="CheckStream",le="+Inf"}'
        values: '0+10x80'
      # CheckAngles is fast (everything under 100 us): no alert for it.
      - series: 'vrc_collisiond_query_latency_seconds_bucket{job="collisiond",instance="a:9151",method="CheckAngles",le="0.0001"}'
        values: '0+10x80'
      - series: 'vrc_collisiond_query_latency_seconds_bucket{job="collisiond",instance="a:9151",method="CheckAngles",le="+Inf"}'
        values: '0+10x80'
      - series: 'up{job="collisiond",instance="a:9151"}'
        values: '1x80'
      - series: 'up{job="collisiond",instance="b:9151"}'
        values: '1x10 0x70'
    promql_expr_test:
      - expr: instance:vrc_collisiond_configurations:rate1m
        eval_time: 10m
        exp_samples:
          - labels: 'instance:vrc_collisiond_configurations:rate1m{job="collisiond",instance="a:9151"}'
            value: 100
          - labels: 'instance:vrc_collisiond_configurations:rate1m{job="collisiond",instance="b:9151"}'
            value: 200
      - expr: job:vrc_collisiond_configurations:rate1m
        eval_time: 10m
        exp_samples:
          - labels: 'job:vrc_collisiond_configurations:rate1m{job="collisiond"}'
            value: 300
      - expr: job:vrc_collisiond_pods_up:count
        eval_time: 10m
        exp_samples:
          - labels: 'job:vrc_collisiond_pods_up:count{job="collisiond"}'
            value: 1
    alert_rule_test:
      - alertname: VrcCollisionLatencyP99High
        eval_time: 4m
        exp_alerts: []           # not yet for 10m
      - alertname: VrcCollisionLatencyP99High
        eval_time: 18m
        exp_alerts:
          - exp_labels: {severity: warning, job: collisiond, method: CheckStream}
            exp_annotations:
              summary: "collisiond CheckStream p99 19.9ms is above the 5 ms objective"
              description: "Add pods (check the HPA), or look for a scene rebuilt over and over (vrc_collisiond_scene_builds_total)."
      - alertname: VrcPodDown
        eval_time: 10m
        exp_alerts:
          - exp_labels: {severity: warning, job: collisiond, instance: "b:9151"}
            exp_annotations:
              summary: "collisiond b:9151 is not answering scrapes"
      - alertname: VrcNoCollisionPods
        eval_time: 10m
        exp_alerts: []
  # The machine box misses cycles, then its watchdog trips; it goes down at the end.
  - interval: 15s
    input_series:
      - series: 'vrc_machinebox_missed_cycles_total{job="machinebox",instance="box:9153"}'
        values: '0x20 3x40'
      - series: 'vrc_machinebox_watchdog_trips_total{job="machinebox",instance="box:9153"}'
        values: '0x30 1x30'
      - series: 'vrc_machinebox_faults_total{job="machinebox",instance="box:9153"}'
        values: '0x60'
      - series: 'up{job="machinebox",instance="box:9153"}'
        values: '1x40 0x20'
    alert_rule_test:
      - alertname: VrcMachineBoxMissingCycles
        eval_time: 4m
        exp_alerts: []
      - alertname: VrcMachineBoxMissingCycles
        eval_time: 6m
        exp_alerts:
          - exp_labels: {severity: critical, job: machinebox, instance: "box:9153"}
            exp_annotations:
              summary: "machine box box:9153 missed 3 interpolation cycles in 5 minutes"
              description: "The cycle overran its slot: CPU throttling or contention on the robot's node, or a slow CAN bus."
      - alertname: VrcMachineBoxWatchdogTripped
        eval_time: 8m
        exp_alerts:
          - exp_labels: {severity: critical, job: machinebox, instance: "box:9153"}
            exp_annotations:
              summary: "machine box box:9153: the stream watchdog halted the arm"
              description: "A setpoint stream stalled or its client went away; the arm stays halted until Reset."
      - alertname: VrcMachineBoxFault
        eval_time: 8m
        exp_alerts: []
      - alertname: VrcMachineBoxDown
        eval_time: 14m
        exp_alerts:
          - exp_labels: {severity: critical}
            exp_annotations:
              summary: "the machine box is not up"
