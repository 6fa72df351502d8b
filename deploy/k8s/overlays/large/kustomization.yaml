# A large cell: several planners, collision pods of 2 cores each scaling 4..24.
apiVersion: kustomize.config.k8s.io/v1beta1
kind: Kustomization
resources:
  - ../../base
labels:
  - pairs: {vrc.io/size: large}
    includeSelectors: false
replicas:
  - {name: collisiond, count: 4}
  - {name: planner, count: 3}
patches:
  - target: {kind: HorizontalPodAutoscaler, name: collisiond}
    patch: |-
      - op: replace
        path: /spec/minReplicas
        value: 4
      - op: replace
        path: /spec/maxReplicas
        value: 24
      - op: replace
        path: /spec/metrics/1/pods/target/averageValue
        value: 80k
  - target: {kind: PodDisruptionBudget, name: collisiond}
    patch: |-
      - op: replace
        path: /spec/maxUnavailable
        value: 25%
  - target: {kind: Deployment, name: collisiond}
    patch: |-
      - op: replace
        path: /spec/template/spec/containers/0/resources
        value: {requests: {cpu: "2", memory: 384Mi}, limits: {cpu: "2", memory: 768Mi}}
      # args/3 is the base's --threads=1 (the test fails the render if the base's order moves;
      # args/2, as this patch once said, replaced --metrics-listen and left --threads=1 last).
      - op: test
        path: /spec/template/spec/containers/0/args/3
        value: --threads=1
      - op: replace
        path: /spec/template/spec/containers/0/args/3
        value: --threads=2
  - target: {kind: Deployment, name: planner}
    patch: |-
      - op: replace
        path: /spec/template/spec/containers/0/resources
        value: {requests: {cpu: "2", memory: 1Gi}, limits: {cpu: "4", memory: 2Gi}}
