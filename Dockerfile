# syntax=docker/dockerfile:1
# The backstep service in a container: built in a Rust image (the dashboard is embedded in
# the binary), run from slim Debian as a non-root user (uid 10001), with the database in /data.
#
#   docker build -t backstep .
#   docker run --rm -p 8080:8080 -v backstep-data:/data backstep

FROM rust:1.95-bookworm AS build
WORKDIR /src
# No npm: the dashboard and uPlot (static/vendor/uplot/) are embedded in the binary.
COPY Cargo.toml Cargo.lock build.rs ./
COPY src src
COPY migrations migrations
COPY benches benches
COPY tests tests
COPY api api
COPY static static
# The `image` profile is the release build without debug info, stripped (Cargo.toml); the
# cache mounts keep the registry and build folder between builds.
RUN --mount=type=cache,target=/usr/local/cargo/registry \
    --mount=type=cache,target=/src/target \
    cargo build --profile image --locked --bin backstep \
    && install -m 0755 target/image/backstep /usr/local/bin/backstep

FROM debian:bookworm-slim AS runtime
RUN apt-get update \
    && apt-get install -y --no-install-recommends ca-certificates \
    && rm -rf /var/lib/apt/lists/* \
    && useradd --system --uid 10001 --user-group --home-dir /app --shell /usr/sbin/nologin backstep \
    && mkdir -p /app /data \
    && chown backstep:backstep /data
WORKDIR /app
COPY --from=build /usr/local/bin/backstep /usr/local/bin/backstep
COPY --from=build /src/api/openapi.yaml /app/api/openapi.yaml
# The shipped exercises; compose mounts ./presets over them (BACKSTEP_PRESETS=/presets).
COPY presets /presets

# Every option of `backstep serve` is an environment variable; these are the container's.
ENV BACKSTEP_ADDR=0.0.0.0:8080 \
    BACKSTEP_DATA=/data \
    BACKSTEP_GRACE=4 \
    BACKSTEP_LOG_FORMAT=json \
    RUST_LOG=info
# Also: BACKSTEP_WORKERS (default: the cores), BACKSTEP_QUEUE (256),
# BACKSTEP_MAX_STEPS, BACKSTEP_MAX_SAMPLES, and for a lab BACKSTEP_AUTH=true with
# BACKSTEP_ADMIN_TOKEN (SPEC 6.6).

VOLUME ["/data"]
EXPOSE 8080
USER backstep:backstep
# `docker stop` sends SIGTERM and waits 10 s: the 4 s grace lets running jobs finish, the
# rest are stored to run again on the next start, and open connections get up to 5 s more
# to close. A longer BACKSTEP_GRACE needs `docker stop -t` (or compose's stop_grace_period)
# of at least the grace + 6 s.
STOPSIGNAL SIGTERM
# The binary asks itself (BACKSTEP_ADDR's port), so the image needs no curl.
HEALTHCHECK --interval=30s --timeout=3s --start-period=10s --retries=3 \
    CMD ["backstep", "health"]
ENTRYPOINT ["backstep"]
CMD ["serve"]
