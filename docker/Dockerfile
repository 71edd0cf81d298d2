# Builds scape from source on Debian bookworm with the same set-up script a newcomer runs.
# Portable code (no -march=native), since the image may run on another CPU than the one that built it.
FROM debian:bookworm
WORKDIR /src/scape
COPY . .
RUN apt-get update && apt-get install -y --no-install-recommends ca-certificates && \
    SCAPE_CMAKE_ARGS=-DSCAPE_NATIVE=OFF scripts/setup.sh --no-run
ENTRYPOINT ["/src/scape/build/tools/scape"]
