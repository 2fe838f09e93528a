# pointandgo on one machine: PostgreSQL, the migrations, the app (one instance or more) and
# Caddy in front for HTTPS. Copy .env.example to .env and fill it in, then:
#
#   docker compose up -d                   (or Debian's docker-compose 1.29: the same file)
#   docker compose up -d --scale app=3     several app instances behind the one proxy
#
# The app and the database sit on a network of their own with no way out (backend); only
# the proxy is on the host's ports.

x-app: &app
  image: ${APP_IMAGE:-pointandgo}
  build: .
  environment:
    POINTANDGO_ENVIRONMENT: production
    POINTANDGO_SECRET_KEY: ${POINTANDGO_SECRET_KEY:?set POINTANDGO_SECRET_KEY in .env (see .env.example)}
    POINTANDGO_DATABASE_URL: postgresql+psycopg://pointandgo:${POSTGRES_PASSWORD:?set POSTGRES_PASSWORD in .env}@db:5432/pointandgo
    # uvicorn takes X-Forwarded-For and -Proto from any address here: nothing but the proxy
    # reaches the app (no published port, an internal network), and the proxy replaces what
    # a client sends with the client's address (deploy/Caddyfile).
    FORWARDED_ALLOW_IPS: "*"
  # Any other POINTANDGO_* setting (server/settings.py) can go in .env: the app takes those
  # and leaves the rest of the file (Compose's own names) alone.
  env_file: ${APP_ENV_FILE:-.env}
  # A small init as PID 1: signals reach the server, and orphaned simulation processes are
  # reaped.
  init: true
  # A stop interrupts the running trials and stores their ends first (their logs flushed,
  # each session closed within 2 s): more than Docker's default 10 s with several sessions.
  stop_grace_period: 60s
  logging: &logs
    options:
      max-size: "20m"
      max-file: "5"
  networks: [backend]

services:
  db:
    image: ${POSTGRES_IMAGE:-postgres:16-bookworm}
    environment:
      POSTGRES_USER: pointandgo
      POSTGRES_PASSWORD: ${POSTGRES_PASSWORD:?set POSTGRES_PASSWORD in .env}
      POSTGRES_DB: pointandgo
    volumes:
      - db-data:/var/lib/postgresql/data
    # Over TCP: the first start's initdb runs a server on the socket only, which is not yet
    # the one the app will reach.
    healthcheck:
      test: ["CMD", "pg_isready", "--host=127.0.0.1", "--username=pointandgo", "--dbname=pointandgo"]
      interval: 5s
      timeout: 5s
      retries: 12
    restart: unless-stopped
    networks: [backend]

  # The schema brought up to date once, before any instance serves: `pointandgo serve`
  # migrates too, but several instances starting at once would each try.
  migrate:
    <<: *app
    command: ["pointandgo", "db", "upgrade"]
    depends_on:
      db:
        condition: service_healthy
    # The image's health check asks a running server, which this is not.
    healthcheck:
      disable: true
    restart: "no"

  app:
    <<: *app
    depends_on:
      db:
        condition: service_healthy
      migrate:
        condition: service_completed_successfully
    restart: unless-stopped

  proxy:
    image: ${PROXY_IMAGE:-caddy:2}
    environment:
      STUDY_DOMAIN: ${STUDY_DOMAIN:?set STUDY_DOMAIN in .env}
      TLS_MODE: ${TLS_MODE:-acme}
    ports:
      - "${HTTPS_PORT:-443}:443"
      - "${HTTPS_PORT:-443}:443/udp"  # HTTP/3
      - "${HTTP_PORT:-80}:80"
    volumes:
      - ./deploy/Caddyfile:/etc/caddy/Caddyfile:ro
      - ${TLS_CERT_DIR:-./deploy/certs}:/certs:ro
      - caddy-data:/data
      - caddy-config:/config
    depends_on: [app]
    restart: unless-stopped
    logging: *logs
    # Names the proxy resolves are Docker's own or the host's, never tried under the host's
    # search domains.
    dns_search: ["."]
    networks: [edge, backend]

networks:
  edge: {}
  backend:
    internal: true

volumes:
  db-data: {}
  caddy-data: {}
  caddy-config: {}
