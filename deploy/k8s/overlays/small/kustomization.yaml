# A small cell: one robot, a planner and 2..4 single-core collision pods.
apiVersion: kustomize.config.k8s.io/v1beta1
kind: Kustomization
resources:
  - ../../base
labels:
  - pairs: {vrc.io/size: small}
    includeSelectors: false
replicas:
  - {name: collisiond, count: 2}
  - {name: planner, count: 1}
patches:
  - target: {kind: HorizontalPodAutoscaler, name: collisiond}
    patch: |-
      - op: replace
        path: /spec/minReplicas
        value: 2
      - op: replace
        path: /spec/maxReplicas
        value: 4
  - target: {kind: Deployment, name: planner}
    patch: |-
      - op: replace
        path: /spec/template/spec/containers/0/resources
        value: {requests: {cpu: 500m, memory: 384Mi}, limits: {cpu: "1", memory: 768Mi}}
