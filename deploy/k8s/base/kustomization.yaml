# vrc on Kubernetes: the base every overlay (small, large) builds on.
#   kubectl kustomize deploy/k8s/overlays/small | kubectl apply -f -
# Image: one image `vrc:latest` holding every binary (on PATH) and the bundled data under
# /opt/vrc/share/vrc; the container's command picks the program.
apiVersion: kustomize.config.k8s.io/v1beta1
kind: Kustomization
namespace: vrc
labels:
  - pairs:
      app.kubernetes.io/part-of: vrc
    includeSelectors: false
resources:
  - namespace.yaml
  - collisiond.yaml
  - planner.yaml
  # One machine box per robot of the planner's list (files/robots.yaml), each on its own node.
  - machinebox/arm-left
  - machinebox/arm-right
  - monitoring.yaml
configMapGenerator:
  # The planner's robots (planner --robots): two arms, each with its machine box by Service DNS.
  # The collision pods hold no robot: the planner sends them each robot's model.
  - name: vrc-robots
    files:
      - robots.yaml=files/robots.yaml
  # The robot model (the planner's and the boxes'): URDF and MoveIt joint limits. The meshes (5 MB, over a ConfigMap's 1 MiB)
  # come from the image through --package-path. tests/deploy/validate.sh checks that these
  # copies equal what the build generates (tools/robotgen).
  - name: vrc-robot
    files:
      - powercube6.urdf=files/powercube6.urdf
      - joint_limits.yaml=files/joint_limits.yaml
  # The cell: the workspace the planner uses when a request carries none, and the scenario
  # (robot, tip link, TCP, A and B) that ties robot and scene together.
  - name: vrc-scene
    files:
      - pick-place.yaml=files/scene-pick-place.yaml
      - scenario-pick-place.yaml=files/scenario-pick-place.yaml
  # prometheus-adapter's rule that turns the pods' CD query counter into the custom metric the
  # collisiond HPA scales on. Mount it as the adapter's --config (or copy it into its values).
  - name: vrc-prometheus-adapter-rules
    files:
      - config.yaml=files/prometheus-adapter-rules.yaml
