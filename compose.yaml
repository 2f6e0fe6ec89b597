# A backstep server for a teaching lab (SPEC 6.6): `docker compose up -d`, then create a
# workspace with the admin token (README, "Teaching labs").
#   BACKSTEP_ADMIN_TOKEN=$(openssl rand -hex 24) docker compose up -d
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

volumes:
  backstep-data:
