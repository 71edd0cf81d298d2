# Headless: the name resolves to every ready replica's address, and scape-client balances sessions
# over them itself (a session and its stream stay on one replica; a ClusterIP would pin the
# client's one connection to one replica).
apiVersion: v1
kind: Service
metadata:
  name: scaped
  labels:
    app.kubernetes.io/name: scaped
spec:
  clusterIP: None
  selector:
    app.kubernetes.io/name: scaped
  ports:
    - name: grpc
      port: 50051
      targetPort: grpc
      protocol: TCP
      appProtocol: grpc
    - name: metrics
      port: 9090
      targetPort: metrics
      protocol: TCP
