# scaped on Kubernetes: `kubectl apply -k docker/k8s` (after creating the secrets, see
# secrets.example.yaml and the README). tests/docker/manifests_test.py checks every object offline.
apiVersion: kustomize.config.k8s.io/v1beta1
kind: Kustomization
labels:
  - pairs:
      app.kubernetes.io/part-of: scape
resources:
  - configmap.yaml
  - deployment.yaml
  - service.yaml
  - pdb.yaml
