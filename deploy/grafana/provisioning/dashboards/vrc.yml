apiVersion: 1
providers:
  - name: vrc
    folder: vrc
    type: file
    disableDeletion: true
    allowUiUpdates: false
    options:
      path: /var/lib/grafana/dashboards
