# A long take as a Kubernetes Indexed Job over the scaped replicas: pod k of 3 fits chunk k of the
# take in /data/take (its frames after an overlap of 8 it fits again, from the take's shape, which
# each pod makes from the take's first frames exactly as chunk 0 does) and writes
# /data/chunks/<k>/chunk.jsonl; the stitch Job then makes the take of them in /data/fit (the
# layout of `scape fit`, with the overlaps' agreement in summary.json). Per take:
#   kubectl apply -f docker/k8s/take-job.yaml
#   kubectl wait --for=condition=complete job/scape-take --timeout=2h
# (the stitch Job waits for the chunks itself). The volume `scape-takes` (a ReadWriteMany claim
# holding take/, e.g. written by `scape capture import`) is the studio's; not part of
# kustomization.yaml. Change completions, parallelism and --chunks together.
apiVersion: batch/v1
kind: Job
metadata:
  name: scape-take
  labels:
    app.kubernetes.io/name: scape-take
spec:
  completionMode: Indexed
  completions: 3
  parallelism: 3
  backoffLimit: 6
  template:
    metadata:
      labels:
        app.kubernetes.io/name: scape-take
    spec:
      restartPolicy: OnFailure
      securityContext:
        runAsNonRoot: true
        runAsUser: 10001
        runAsGroup: 10001
        fsGroup: 10001
        seccompProfile:
          type: RuntimeDefault
      containers:
        - name: chunk
          image: scape:latest
          imagePullPolicy: IfNotPresent
          # JOB_COMPLETION_INDEX is the pod's index, 0 .. completions − 1.
          command: ["/bin/sh", "-c"]
          args:
            - >-
              exec /usr/local/bin/scape-client --server scaped:50051
              --tls-ca /etc/scaped/tls/ca.crt --tls-server-name scaped
              --token-file /etc/scaped/token/token
              stream --capture /data/take --chunks 3 --overlap 8
              --chunk "$JOB_COMPLETION_INDEX" --out "/data/chunks/$JOB_COMPLETION_INDEX"
              --no-progress
          resources:
            requests:
              cpu: 500m
              memory: 512Mi
            limits:
              cpu: "1"
              memory: 1Gi
          securityContext:
            allowPrivilegeEscalation: false
            readOnlyRootFilesystem: true
            capabilities:
              drop: ["ALL"]
          volumeMounts:
            - name: data
              mountPath: /data
            - name: token
              mountPath: /etc/scaped/token
              readOnly: true
            - name: tls
              mountPath: /etc/scaped/tls
              readOnly: true
      volumes:
        - name: data
          persistentVolumeClaim:
            claimName: scape-takes
        - name: token
          secret:
            secretName: scaped-token
        - name: tls
          secret:
            secretName: scaped-tls
---
# The take from its chunks, once all three have written theirs.
apiVersion: batch/v1
kind: Job
metadata:
  name: scape-take-stitch
  labels:
    app.kubernetes.io/name: scape-take-stitch
spec:
  backoffLimit: 6
  template:
    metadata:
      labels:
        app.kubernetes.io/name: scape-take-stitch
    spec:
      restartPolicy: OnFailure
      securityContext:
        runAsNonRoot: true
        runAsUser: 10001
        runAsGroup: 10001
        fsGroup: 10001
        seccompProfile:
          type: RuntimeDefault
      containers:
        - name: stitch
          image: scape:latest
          imagePullPolicy: IfNotPresent
          command: ["/bin/sh", "-c"]
          args:
            - >-
              until [ -s /data/chunks/0/chunk.jsonl ] && [ -s /data/chunks/1/chunk.jsonl ]
              && [ -s /data/chunks/2/chunk.jsonl ]; do sleep 10; done;
              exec /usr/local/bin/scape-client --server scaped:50051
              --tls-ca /etc/scaped/tls/ca.crt --tls-server-name scaped
              --token-file /etc/scaped/token/token
              stitch --capture /data/take --out /data/fit
              /data/chunks/0/chunk.jsonl /data/chunks/1/chunk.jsonl /data/chunks/2/chunk.jsonl
          resources:
            requests:
              cpu: 500m
              memory: 512Mi
            limits:
              cpu: "1"
              memory: 1Gi
          securityContext:
            allowPrivilegeEscalation: false
            readOnlyRootFilesystem: true
            capabilities:
              drop: ["ALL"]
          volumeMounts:
            - name: data
              mountPath: /data
            - name: token
              mountPath: /etc/scaped/token
              readOnly: true
            - name: tls
              mountPath: /etc/scaped/tls
              readOnly: true
      volumes:
        - name: data
          persistentVolumeClaim:
            claimName: scape-takes
        - name: token
          secret:
            secretName: scaped-token
        - name: tls
          secret:
            secretName: scaped-tls
