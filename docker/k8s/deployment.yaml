# Three scaped replicas. Probes ask grpc.health.v1 through scape-client (kubelet's own gRPC probes
# cannot speak TLS): readiness turns false as soon as a replica drains, so new sessions go
# elsewhere, and clients move its open streams themselves.
apiVersion: apps/v1
kind: Deployment
metadata:
  name: scaped
  labels:
    app.kubernetes.io/name: scaped
spec:
  replicas: 3
  selector:
    matchLabels:
      app.kubernetes.io/name: scaped
  strategy:
    type: RollingUpdate
    rollingUpdate:
      maxUnavailable: 0
      maxSurge: 1
  template:
    metadata:
      labels:
        app.kubernetes.io/name: scaped
      annotations:
        prometheus.io/scrape: "true"
        prometheus.io/port: "9090"
        prometheus.io/path: /metrics
    spec:
      # scaped's --shutdown-grace (20 s) plus time to answer the drained frames and exit.
      terminationGracePeriodSeconds: 30
      securityContext:
        runAsNonRoot: true
        runAsUser: 10001
        runAsGroup: 10001
        fsGroup: 10001
        seccompProfile:
          type: RuntimeDefault
      affinity:
        podAntiAffinity:
          preferredDuringSchedulingIgnoredDuringExecution:
            - weight: 100
              podAffinityTerm:
                topologyKey: kubernetes.io/hostname
                labelSelector:
                  matchLabels:
                    app.kubernetes.io/name: scaped
      containers:
        - name: scaped
          image: scape:latest
          imagePullPolicy: IfNotPresent
          args: ["--config", "/etc/scaped/scaped.toml"]
          env:
            - name: XDG_CACHE_HOME
              value: /tmp
          ports:
            - name: grpc
              containerPort: 50051
              protocol: TCP
            - name: metrics
              containerPort: 9090
              protocol: TCP
          resources:
            requests:
              cpu: "4"
              memory: 2Gi
            limits:
              cpu: "4"
              memory: 2Gi
          startupProbe:
            exec:
              command: &health ["/usr/local/bin/scape-client", "--server", "127.0.0.1:50051",
                                "--tls-ca", "/etc/scaped/tls/ca.crt", "--tls-server-name",
                                "scaped", "--timeout", "4", "health"]
            periodSeconds: 2
            failureThreshold: 60
          readinessProbe:
            exec:
              command: *health
            periodSeconds: 5
            timeoutSeconds: 5
            failureThreshold: 1
          livenessProbe:
            exec:
              command: *health
            periodSeconds: 10
            timeoutSeconds: 5
            failureThreshold: 3
          securityContext:
            allowPrivilegeEscalation: false
            readOnlyRootFilesystem: true
            capabilities:
              drop: ["ALL"]
          volumeMounts:
            - name: config
              mountPath: /etc/scaped/scaped.toml
              subPath: scaped.toml
              readOnly: true
            - name: token
              mountPath: /etc/scaped/token
              readOnly: true
            - name: tls
              mountPath: /etc/scaped/tls
              readOnly: true
            - name: tmp
              mountPath: /tmp
      volumes:
        - name: config
          configMap:
            name: scaped-config
        - name: token
          secret:
            secretName: scaped-token
        - name: tls
          secret:
            secretName: scaped-tls
        - name: tmp
          emptyDir: {}
