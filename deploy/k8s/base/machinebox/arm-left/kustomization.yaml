# The machine box of robot arm_left (deploy/k8s/base/files/robots.yaml names it by its Service,
# machinebox-arm-left.vrc.svc.cluster.local:50053): the box template named machinebox-arm-left,
# its pods labelled vrc.io/robot=arm-left (on the selectors too, so that its Service and its
# NetworkPolicy reach only this box), on the node wired to this arm's CAN bus:
#   kubectl label node NODE vrc.io/robot-cell=cell-1 vrc.io/machinebox=arm-left
apiVersion: kustomize.config.k8s.io/v1beta1
kind: Kustomization
resources:
  - ../template
nameSuffix: -arm-left
labels:
  - pairs: {vrc.io/robot: arm-left}
    includeSelectors: false
    includeTemplates: true
patches:
  - target: {kind: Deployment, name: machinebox}
    patch: |-
      - {op: add, path: /spec/selector/matchLabels/vrc.io~1robot, value: arm-left}
      - {op: test, path: /spec/template/spec/nodeSelector, value: {vrc.io/robot-cell: cell-1}}
      - {op: add, path: /spec/template/spec/nodeSelector/vrc.io~1machinebox, value: arm-left}
  - target: {kind: Service, name: machinebox}
    patch: |-
      - {op: add, path: /spec/selector/vrc.io~1robot, value: arm-left}
  - target: {kind: NetworkPolicy, name: machinebox}
    patch: |-
      - {op: add, path: /spec/podSelector/matchLabels/vrc.io~1robot, value: arm-left}
