# scape's images, built from source on Debian bookworm by the README's set-up command (the same
# steps a newcomer runs: packages, build, the main job, which learns the embedded default model).
# Portable code (no -march=native): the image may run on another CPU than the one that built it.
#
#   docker build -f docker/Dockerfile -t scape .                  the runtime image (default)
#   docker build -f docker/Dockerfile --target build -t scape-dev .   the whole build tree
#
# The runtime image is debian:bookworm-slim with scaped, scape-client and scape, only the shared
# libraries they load (docker/collect_runtime.sh, which tests/docker/runtime_root_test.sh runs
# chrooted without a container runtime) and the default model at /opt/scape/default.scape (mount
# another over it, or pass --model). It runs scaped as user scape (10001) with the Prometheus
# endpoint on 9090 and JSON logs; HEALTHCHECK asks grpc.health.v1 through scape-client.

FROM debian:bookworm AS build
WORKDIR /src/scape
COPY . .
RUN apt-get update && apt-get install -y --no-install-recommends ca-certificates && \
    SCAPE_CMAKE_ARGS=-DSCAPE_NATIVE=OFF scripts/setup.sh && \
    docker/collect_runtime.sh build /runtime out/default.scape && \
    rm -rf /var/lib/apt/lists/*

FROM debian:bookworm-slim AS runtime
COPY --from=build /runtime/ /
# Mesa (the OSMesa renderer) keeps its shader cache under the cache home.
ENV XDG_CACHE_HOME=/tmp
USER 10001:10001
WORKDIR /opt/scape
EXPOSE 50051 9090
HEALTHCHECK --interval=10s --timeout=5s --start-period=30s --retries=3 \
  CMD ["/usr/local/bin/scape-client", "--server", "127.0.0.1:50051", "--timeout", "4", "health"]
STOPSIGNAL SIGTERM
ENTRYPOINT ["/usr/local/bin/scaped"]
CMD ["--model", "/opt/scape/default.scape", "--listen-address", "0.0.0.0:50051", \
     "--metrics-address", "0.0.0.0:9090", "--log-format", "json"]
