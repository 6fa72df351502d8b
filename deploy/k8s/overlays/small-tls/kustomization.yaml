# The small cell with mutual TLS and the authorization policy (components/tls; needs
# cert-manager). Any overlay gets the same by listing the component.
#   kubectl kustomize deploy/k8s/overlays/small-tls | kubectl apply -f -
apiVersion: kustomize.config.k8s.io/v1beta1
kind: Kustomization
namespace: vrc
resources:
  - ../small
components:
  - ../../components/tls
