# Three scaped replicas and a client job streaming a synthetic walk across them. The job's
# scape-client resolves the service name `scaped` to every replica's address (Docker's DNS answers
# with all of them), balances sessions over them and moves a stream to another replica when one
# dies (try `docker compose kill scaped-2` during the job).
#
#   docker compose -f docker/compose.yaml up --build --abort-on-container-exit job
name: scape
services:
  scaped:
    build:
      context: ..
      dockerfile: docker/Dockerfile
    image: scape:latest
    command: ["--model", "/opt/scape/default.scape", "--listen-address", "0.0.0.0:50051",
              "--metrics-address", "0.0.0.0:9090", "--log-format", "json",
              "--worker-threads", "2", "--shutdown-grace", "20"]
    deploy:
      replicas: 3
      resources:
        limits:
          cpus: "2"
    # SIGTERM drains: in-flight frames get --shutdown-grace, then are cancelled.
    stop_grace_period: 30s
    expose: ["50051", "9090"]
  job:
    image: scape:latest
    depends_on:
      scaped:
        condition: service_healthy
    entrypoint: ["/bin/sh", "-ec"]
    command:
      - |
        scape synth --generator procedural --subjects 1 --frames 60 --motion walk --out /tmp/capture
        scape-client --server scaped:50051 --retries 3 stream --capture /tmp/capture \
          --out /tmp/fit --no-progress
        scape-client --server scaped:50051 health
