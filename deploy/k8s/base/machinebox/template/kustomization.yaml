# One machine box: the Deployment, Service and NetworkPolicy every robot's box is made of. Not
# rendered alone: each robot's directory (arm-left, arm-right) takes it with its own name suffix,
# its robot label on the selectors and its own node (see there).
apiVersion: kustomize.config.k8s.io/v1beta1
kind: Kustomization
resources:
  - machinebox.yaml
