# scaped's options (its --config file: keys are the flag names). The token and the TLS files come
# from the Secrets mounted at /etc/scaped/token and /etc/scaped/tls.
apiVersion: v1
kind: ConfigMap
metadata:
  name: scaped-config
data:
  scaped.toml: |
    listen-address = "0.0.0.0:50051"
    metrics-address = "0.0.0.0:9090"
    model = "/opt/scape/default.scape"
    renderer = "cpu"
    # One frame per core at once; the pod's CPU request is whole cores (Guaranteed QoS), so a
    # kubelet with the static CPU manager gives each replica cores of its own.
    worker-threads = 4
    max-concurrent-fits = 8
    max-sessions = 64
    # SIGTERM: in-flight frames get this long; terminationGracePeriodSeconds leaves 10 s more.
    shutdown-grace = 20
    log-format = "json"
    log-level = "info"
    auth-token-file = "/etc/scaped/token/token"
    tls-cert = "/etc/scaped/tls/tls.crt"
    tls-key = "/etc/scaped/tls/tls.key"
