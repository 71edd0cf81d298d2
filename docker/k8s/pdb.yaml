# Voluntary disruptions (node drains, upgrades) take one replica at a time.
apiVersion: policy/v1
kind: PodDisruptionBudget
metadata:
  name: scaped
spec:
  maxUnavailable: 1
  selector:
    matchLabels:
      app.kubernetes.io/name: scaped
