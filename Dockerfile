# syntax=docker/dockerfile:1
# The backstep service in a container: built in a Rust image (with npm for the dashboard's
# plot library), run from slim Debian as a non-root user, with the database in /data.
#
#   docker build -t backstep .
#   docker run --rm -p 8080:8080 -v backstep-data:/data backstep

FROM rust:1.95-bookworm AS build
WORKDIR /src
RUN apt-get update \
    && apt-get install -y --no-install-recommends nodejs npm \
    && rm -rf /var/lib/apt/lists/*
# uPlot, the dashboard's one runtime dependency (node_modules/uplot/dist).
COPY package.json package-lock.json ./
RUN npm ci --omit=dev --ignore-scripts --no-audit --no-fund
COPY Cargo.toml Cargo.lock ./
COPY src src
COPY migrations migrations
COPY benches benches
COPY tests tests
COPY api api
COPY static static
# The cache mounts keep the registry and build folder between builds; the binary is copied
# out of the cached target folder.
RUN --mount=type=cache,target=/usr/local/cargo/registry \
    --mount=type=cache,target=/src/target \
    cargo build --release --locked --bin backstep \
    && install -m 0755 target/release/backstep /usr/local/bin/backstep

FROM debian:bookworm-slim AS runtime
RUN apt-get update \
    && apt-get install -y --no-install-recommends ca-certificates curl \
    && rm -rf /var/lib/apt/lists/* \
    && useradd --system --uid 10001 --user-group --home-dir /app --shell /usr/sbin/nologin backstep \
    && mkdir -p /app /data \
    && chown backstep:backstep /data
WORKDIR /app
COPY --from=build /usr/local/bin/backstep /usr/local/bin/backstep
COPY --from=build /src/static /app/static
COPY --from=build /src/node_modules/uplot/dist /app/node_modules/uplot/dist
COPY --from=build /src/api/openapi.yaml /app/api/openapi.yaml

# Every option of `backstep serve` is an environment variable; these are the container's.
ENV BACKSTEP_ADDR=0.0.0.0:8080 \
    BACKSTEP_DATA=/data \
    BACKSTEP_STATIC=/app/static \
    BACKSTEP_VENDOR=/app/node_modules/uplot/dist \
    BACKSTEP_GRACE=8 \
    BACKSTEP_LOG_FORMAT=json \
    RUST_LOG=info
# Also: BACKSTEP_WORKERS (default: the cores), BACKSTEP_QUEUE (256),
# BACKSTEP_MAX_STEPS, BACKSTEP_MAX_SAMPLES.

VOLUME ["/data"]
EXPOSE 8080
USER backstep:backstep
# `docker stop` sends SIGTERM and waits 10 s: the 8 s grace lets running jobs finish, and
# the rest are stored to run again on the next start.
STOPSIGNAL SIGTERM
HEALTHCHECK --interval=30s --timeout=3s --start-period=10s --retries=3 \
    CMD curl -fsS "http://127.0.0.1:${BACKSTEP_ADDR##*:}/api/health" > /dev/null || exit 1
ENTRYPOINT ["backstep"]
CMD ["serve"]
