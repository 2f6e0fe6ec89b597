# A backstep server for a teaching lab (SPEC 6.6): `docker compose up -d`, then create a
# workspace with the admin token (docs/LAB.md).
#   BACKSTEP_ADMIN_TOKEN=$(openssl rand -hex 24) docker compose up -d
# The profile `replicas` is PostgreSQL and three replicas sharing it (SPEC 6.7), open
# (no --auth), on ports 8081-8083 (the file needs BACKSTEP_ADMIN_TOKEN set all the same):
#   BACKSTEP_ADMIN_TOKEN=unused-here-0123456789 docker compose --profile replicas \
#     up -d postgres replica1 replica2 replica3
services:
  backstep:
    build: .
    image: backstep
    ports:
      - "8080:8080"
    environment:
      BACKSTEP_AUTH: "true"
      # Required with auth, at least 16 characters; set it in the shell or in a .env file.
      BACKSTEP_ADMIN_TOKEN: ${BACKSTEP_ADMIN_TOKEN:?set BACKSTEP_ADMIN_TOKEN}
      BACKSTEP_WORKERS: ${BACKSTEP_WORKERS:-2}
      BACKSTEP_QUEUE: ${BACKSTEP_QUEUE:-256}
      BACKSTEP_GRACE: ${BACKSTEP_GRACE:-4}
    volumes:
      - backstep-data:/data
    # SIGTERM, then the grace for running jobs and up to 5 s for connections to close.
    stop_grace_period: 15s
    healthcheck:
      test: ["CMD", "curl", "-fsS", "http://127.0.0.1:8080/api/health"]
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
      POSTGRES_PASSWORD: ${BACKSTEP_DB_PASSWORD:-backstep}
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
      BACKSTEP_DATABASE: postgres://backstep:${BACKSTEP_DB_PASSWORD:-backstep}@postgres:5432/backstep
      BACKSTEP_WORKERS: ${BACKSTEP_WORKERS:-2}
      BACKSTEP_GRACE: ${BACKSTEP_GRACE:-4}
      BACKSTEP_LEASE: ${BACKSTEP_LEASE:-10}
    depends_on:
      postgres:
        condition: service_healthy
    stop_grace_period: 15s
    healthcheck:
      test: ["CMD", "curl", "-fsS", "http://127.0.0.1:8080/api/health"]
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
