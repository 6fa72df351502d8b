# Alerting rules for vrc. Objectives: a collision check (CheckStream message, CheckBatch,
# CheckAngles ...) answered within 5 ms at p99; a machine box that never misses a cycle.
groups:
  - name: vrc-alerts
    rules:
      - alert: VrcCollisionLatencyP99High
        expr: job_method:vrc_collisiond_query_latency_seconds:p99{method=~"Check.*"} > 0.005
        for: 10m
        labels: {severity: warning}
        annotations:
          summary: "collisiond {{ $labels.method }} p99 {{ $value | humanizeDuration }} is above the 5 ms objective"
          description: "Add pods (check the HPA), or look for a scene rebuilt over and over (vrc_collisiond_scene_builds_total)."
      - alert: VrcMachineBoxMissingCycles
        expr: increase(vrc_machinebox_missed_cycles_total[5m]) > 0
        labels: {severity: critical}
        annotations:
          summary: "machine box {{ $labels.instance }} missed {{ $value }} interpolation cycles in 5 minutes"
          description: "The cycle overran its slot: CPU throttling or contention on the robot's node, or a slow CAN bus."
      - alert: VrcMachineBoxWatchdogTripped
        expr: increase(vrc_machinebox_watchdog_trips_total[5m]) > 0
        labels: {severity: critical}
        annotations:
          summary: "machine box {{ $labels.instance }}: the stream watchdog halted the arm"
          description: "A setpoint stream stalled or its client went away; the arm stays halted until Reset."
      - alert: VrcMachineBoxFault
        expr: increase(vrc_machinebox_faults_total[5m]) > 0
        labels: {severity: critical}
        annotations:
          summary: "machine box {{ $labels.instance }} entered FAULT"
      - alert: VrcPodDown
        expr: up{job=~"collisiond|planner|machinebox"} == 0
        for: 2m
        labels: {severity: warning}
        annotations:
          summary: "{{ $labels.job }} {{ $labels.instance }} is not answering scrapes"
      - alert: VrcNoCollisionPods
        expr: absent(up{job="collisiond"} == 1)
        for: 1m
        labels: {severity: critical}
        annotations:
          summary: "no collisiond pod is up: planning with pods cannot run"
      - alert: VrcMachineBoxDown
        expr: absent(up{job="machinebox"} == 1)
        for: 1m
        labels: {severity: critical}
        annotations:
          summary: "the machine box is not up"
