# A backstep server for a teaching lab (SPEC 6.6; docs/LAB.md walks through it):
#   BACKSTEP_ADMIN_TOKEN=$(openssl rand -hex 24) docker compose up -d
# then open http://localhost:8080/#/lab, sign in with the admin token and create a
# workspace. The exercises of ./presets (lab1 ships) are mounted read-only.
# Secrets have no defaults: the server refuses to start without a BACKSTEP_ADMIN_TOKEN of
# 16 characters or more, PostgreSQL without BACKSTEP_DB_PASSWORD.
# TLS: put a reverse proxy (Caddy, nginx, Traefik) in front that terminates HTTPS and
# forwards websockets (`/api/jobs/*/stream`); publish only the proxy's port to students.
# The profile `replicas` is PostgreSQL and three replicas sharing it (SPEC 6.7), open
# (no --auth), on ports 8081-8083:
#   BACKSTEP_DB_PASSWORD=$(openssl rand -hex 16) docker compose --profile replicas \
#     up -d postgres replica1 replica2 replica3
services:
  backstep:
    build: .
    image: backstep
    ports:
      - "${BACKSTEP_PORT:-8080}:${BACKSTEP_PORT:-8080}"
    environment:
      BACKSTEP_ADDR: 0.0.0.0:${BACKSTEP_PORT:-8080}
      BACKSTEP_AUTH: "true"
      # Required, at least 16 characters (the server refuses to start otherwise); set it
      # in the shell or in a .env file.
      BACKSTEP_ADMIN_TOKEN: ${BACKSTEP_ADMIN_TOKEN:-}
      BACKSTEP_PRESETS: /presets
      BACKSTEP_WORKERS: ${BACKSTEP_WORKERS:-2}
      BACKSTEP_QUEUE: ${BACKSTEP_QUEUE:-256}
      BACKSTEP_GRACE: ${BACKSTEP_GRACE:-4}
    volumes:
      - backstep-data:/data
      - ./presets:/presets:ro
    # SIGTERM, then the grace for running jobs and up to 5 s for connections to close.
    stop_grace_period: 15s
    healthcheck:
      test: ["CMD", "backstep", "health"]
      interval: 30s
      timeout: 3s
      start_period: 10s
      retries: 3
    restart: unless-stopped

  postgres:
    profiles: ["replicas"]
    image: postgres:15
    environment:
      POSTGRES_USER: backstep
      # Required: the image refuses to initialise without a password.
      POSTGRES_PASSWORD: ${BACKSTEP_DB_PASSWORD:-}
      POSTGRES_DB: backstep
    volumes:
      - backstep-postgres:/var/lib/postgresql/data
    healthcheck:
      test: ["CMD", "pg_isready", "-U", "backstep", "-d", "backstep"]
      interval: 5s
      timeout: 3s
      retries: 10
    restart: unless-stopped

  replica1: &replica
    profiles: ["replicas"]
    build: .
    image: backstep
    ports:
      - "8081:8080"
    environment:
      BACKSTEP_DATABASE: postgres://backstep:${BACKSTEP_DB_PASSWORD:-}@postgres:5432/backstep
      BACKSTEP_WORKERS: ${BACKSTEP_WORKERS:-2}
      BACKSTEP_GRACE: ${BACKSTEP_GRACE:-4}
      BACKSTEP_LEASE: ${BACKSTEP_LEASE:-10}
    depends_on:
      postgres:
        condition: service_healthy
    stop_grace_period: 15s
    healthcheck:
      test: ["CMD", "backstep", "health"]
      interval: 30s
      timeout: 3s
      start_period: 10s
      retries: 3
    restart: unless-stopped
  replica2:
    <<: *replica
    ports:
      - "8082:8080"
  replica3:
    <<: *replica
    ports:
      - "8083:8080"

volumes:
  backstep-data:
  backstep-postgres:
