# The Secrets the Deployment mounts, as examples: create real ones instead of applying this file,
#   kubectl create secret generic scaped-token --from-file=token=./token
#   kubectl create secret generic scaped-tls --from-file=tls.crt=server.pem \
#     --from-file=tls.key=server.key --from-file=ca.crt=ca.pem
# (cert-manager's Certificates make the same keys). The server certificate must name `scaped`:
# the probes check it against that name.
# Not part of kustomization.yaml, so `kubectl apply -k` never installs these placeholders.
apiVersion: v1
kind: Secret
metadata:
  name: scaped-token
type: Opaque
stringData:
  token: replace-with-a-long-random-token
---
apiVersion: v1
kind: Secret
metadata:
  name: scaped-tls
type: kubernetes.io/tls
stringData:
  tls.crt: |
    -----BEGIN CERTIFICATE-----
    replace with the server certificate chain (PEM)
    -----END CERTIFICATE-----
  tls.key: |
    -----BEGIN PRIVATE KEY-----
    replace with the server key (PEM)
    -----END PRIVATE KEY-----
  ca.crt: |
    -----BEGIN CERTIFICATE-----
    replace with the CA certificate that signed it (PEM)
    -----END CERTIFICATE-----
