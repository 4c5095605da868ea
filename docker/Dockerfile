# syntax=docker/dockerfile:1
#
# uavsim-server container image.
#
#   docker build -f docker/Dockerfile -t uavsim-server .      # from the repo root
#   docker run --rm -p 50051:50051 uavsim-server
#
# Stage 1 builds the release binary of `uavsim-server` only; a first layer
# compiles the dependencies against stub sources so that editing the code
# does not rebuild them. Stage 2 is debian:bookworm-slim with the binary and
# an unprivileged user. The builder is the *bookworm* variant of the Rust
# image so the binary's glibc matches the runtime's.

ARG RUST_VERSION=1.95
ARG DEBIAN_RELEASE=bookworm

############################ build ############################
FROM rust:${RUST_VERSION}-slim-${DEBIAN_RELEASE} AS build
WORKDIR /src
ENV CARGO_TERM_COLOR=never \
    CARGO_INCREMENTAL=0

# --- dependency layer: manifests + stub sources of every workspace member ---
COPY Cargo.toml Cargo.lock ./
COPY sim/Cargo.toml sim/Cargo.toml
COPY proto/Cargo.toml proto/Cargo.toml
COPY server/Cargo.toml server/Cargo.toml
COPY clients/rust/Cargo.toml clients/rust/Cargo.toml
RUN set -eux; \
    mkdir -p sim/src sim/benches proto/src server/src clients/rust/src; \
    touch sim/src/lib.rs proto/src/lib.rs server/src/lib.rs clients/rust/src/lib.rs; \
    echo 'fn main() {}' > sim/benches/sim.rs; \
    echo 'fn main() {}' > proto/build.rs; \
    echo 'fn main() {}' > server/src/main.rs; \
    cargo build --release --locked -p uavsim-server; \
    rm -rf sim proto server clients

# --- the real sources (only what uavsim-server needs, plus the workspace's
#     other members' manifests so the workspace resolves) ---
COPY sim sim
COPY proto proto
COPY server server
COPY clients/rust/Cargo.toml clients/rust/Cargo.toml
# COPY keeps the build context's mtimes, which may be older than the stub
# build above: touch the sources so cargo rebuilds the workspace crates.
RUN set -eux; \
    mkdir -p clients/rust/src && touch clients/rust/src/lib.rs; \
    find sim proto server -type f \( -name '*.rs' -o -name '*.proto' \) -exec touch {} +; \
    cargo build --release --locked -p uavsim-server --bin uavsim-server; \
    install -D -m 0755 target/release/uavsim-server /out/uavsim-server; \
    /out/uavsim-server --version

############################ runtime ############################
FROM debian:${DEBIAN_RELEASE}-slim AS runtime

# Numeric uid/gid so Kubernetes' runAsNonRoot can verify it.
ARG UID=10001
ARG GID=10001
RUN set -eux; \
    groupadd --system --gid "${GID}" uavsim; \
    useradd --system --uid "${UID}" --gid "${GID}" --no-create-home \
        --home-dir /nonexistent --shell /usr/sbin/nologin uavsim

COPY --from=build /out/uavsim-server /usr/local/bin/uavsim-server

# Every server flag has a UAVSIM_* twin (see `uavsim-server --help`).
# Inside the container the server listens on every interface.
ENV UAVSIM_LISTEN=0.0.0.0:50051 \
    UAVSIM_LOG=info

USER 10001:10001
# gRPC; and the metrics port, served when UAVSIM_METRICS_LISTEN=0.0.0.0:9090.
EXPOSE 50051 9090

# The probe asks grpc.health.v1.Health/Check (service "") on loopback, at
# UAVSIM_LISTEN's port (so `-e UAVSIM_LISTEN=0.0.0.0:7000` moves it too), and
# exits 0 when SERVING. `|| exit 1` maps every other outcome (including a
# usage error, exit 2, which Docker reserves) to "unhealthy".
HEALTHCHECK --interval=10s --timeout=5s --start-period=10s --retries=3 \
    CMD uavsim-server healthcheck --timeout 3 || exit 1

# SIGTERM (docker stop, Kubernetes) drains RPCs for UAVSIM_SHUTDOWN_GRACE
# seconds (default 5) and exits; the server handles it itself as PID 1.
STOPSIGNAL SIGTERM
ENTRYPOINT ["/usr/local/bin/uavsim-server"]
CMD []
