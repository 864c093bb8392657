# gaintune's HTTP service. Build: docker build -t gaintune .
# Run:   docker run -p 8080:8080 gaintune      (listens on 0.0.0.0:8080 inside)
# With auth: docker run -e GAINTUNE_TOKEN=... -p 8080:8080 gaintune
# Under a DNS name (a Kubernetes Service, a proxy), say it, or requests naming it get
# 421 (the Host allow-list: IP addresses and localhost are always answered):
#            docker run -p 8080:8080 gaintune serve --addr 0.0.0.0:8080 --log-json --allow-host gaintune.internal
#
# Stage 1: release build with the pinned toolchain and Cargo.lock.
FROM rust:1.95-slim-bookworm AS build
WORKDIR /src
COPY Cargo.toml Cargo.lock ./
COPY src ./src
COPY examples ./examples
COPY benches ./benches
COPY tests ./tests
COPY api ./api
RUN cargo build --release --locked --bin gaintune

# Stage 2: a small runtime image, non-root.
FROM debian:bookworm-slim
RUN apt-get update \
 && apt-get install -y --no-install-recommends curl ca-certificates \
 && rm -rf /var/lib/apt/lists/* \
 && useradd --system --uid 10001 --no-create-home gaintune
COPY --from=build /src/target/release/gaintune /usr/local/bin/gaintune
USER gaintune
EXPOSE 8080
HEALTHCHECK --interval=10s --timeout=3s --start-period=5s --retries=3 \
  CMD curl -fsS http://127.0.0.1:8080/healthz || exit 1
ENTRYPOINT ["gaintune"]
CMD ["serve", "--addr", "0.0.0.0:8080", "--log-json"]
