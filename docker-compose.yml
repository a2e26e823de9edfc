# XC Ski Lab deployment (copy .env.example to .env and set the passwords first).
#
#   docker compose up -d                       full stack: app + PostgreSQL + Dask scheduler + workers
#   docker compose --profile lite up app-lite  one container: app with SQLite and its in-process pool
#
# What runs where: `app` serves the API and the dashboard and moves queued jobs from the job table
# (PostgreSQL, the source of truth) to the Dask scheduler; `worker` containers run the same job
# functions and write progress and results straight to PostgreSQL and to the shared `xcski-data`
# volume (uploads are read from it, result arrays written to it), so the app and every worker mount it
# at /data. More workers: `docker compose up -d --scale worker=4`.

name: xcski

x-image: &image
  image: ${XCSKI_IMAGE:-xcski-lab:0.1.0}
  build:
    context: .
    dockerfile: Dockerfile
  restart: unless-stopped

x-database-url: &database-url postgresql+psycopg://${POSTGRES_USER:-xcski}:${POSTGRES_PASSWORD:?set POSTGRES_PASSWORD in .env}@postgres:5432/${POSTGRES_DB:-xcski}

services:
  postgres:
    image: postgres:15.10-bookworm
    restart: unless-stopped
    environment:
      POSTGRES_USER: ${POSTGRES_USER:-xcski}
      POSTGRES_PASSWORD: ${POSTGRES_PASSWORD:?set POSTGRES_PASSWORD in .env}
      POSTGRES_DB: ${POSTGRES_DB:-xcski}
    volumes:
      - xcski-pgdata:/var/lib/postgresql/data
    healthcheck:
      test: ["CMD-SHELL", "pg_isready -U $${POSTGRES_USER} -d $${POSTGRES_DB}"]
      interval: 5s
      timeout: 5s
      retries: 20

  scheduler:
    <<: *image
    command: ["dask", "scheduler", "--host", "0.0.0.0", "--port", "8786", "--dashboard-address", ":8787"]
    healthcheck:
      test: ["CMD", "python", "-c", "import socket; socket.create_connection(('127.0.0.1', 8786), 3)"]
      interval: 10s
      timeout: 5s
      retries: 10

  worker:
    <<: *image
    # A Dask worker that loses the scheduler shuts down; `restart: unless-stopped` (from x-image)
    # brings it back, and the app re-queues what the lost scheduler had.
    # One thread per worker process: a job keeps one core busy with compiled numerics, and one job
    # per process means a crash (or the OOM killer) takes one job with it, which is then re-queued.
    command: ["dask", "worker", "tcp://scheduler:8786", "--nthreads", "1", "--nworkers", "${XCSKI_WORKER_PROCESSES:-2}", "--memory-limit", "${XCSKI_WORKER_MEMORY:-4GiB}", "--no-dashboard"]
    environment:
      XCSKI_DATA_DIR: /data
    volumes:
      - xcski-data:/data
    depends_on:
      scheduler:
        condition: service_healthy
      postgres:
        condition: service_healthy

  app:
    <<: *image
    command: ["xcski", "serve", "--host", "0.0.0.0", "--port", "8000"]
    environment:
      XCSKI_DATA_DIR: /data
      XCSKI_DATABASE_URL: *database-url
      XCSKI_DASK_SCHEDULER: tcp://scheduler:8786
      # How many jobs the app keeps on the cluster at once (worker containers × processes).
      XCSKI_WORKERS: ${XCSKI_CLUSTER_SLOTS:-2}
      XCSKI_ADMIN_EMAIL: ${XCSKI_ADMIN_EMAIL:-admin@xcski.local}
      XCSKI_ADMIN_PASSWORD: ${XCSKI_ADMIN_PASSWORD:-}
      XCSKI_TEAM_NAME: ${XCSKI_TEAM_NAME:-My team}
      XCSKI_MAX_UPLOAD_MB: ${XCSKI_MAX_UPLOAD_MB:-512}
      XCSKI_SESSION_HOURS: ${XCSKI_SESSION_HOURS:-12}
      XCSKI_LOG_LEVEL: ${XCSKI_LOG_LEVEL:-INFO}
      XCSKI_WEB_WORKERS: ${XCSKI_WEB_WORKERS:-2}
    ports:
      - "${XCSKI_PUBLISH:-127.0.0.1:8000}:8000"
    volumes:
      - xcski-data:/data
    depends_on:
      postgres:
        condition: service_healthy
      scheduler:
        condition: service_healthy
    healthcheck:
      test: ["CMD", "python", "-c", "import sys, urllib.request; sys.exit(urllib.request.urlopen('http://127.0.0.1:8000/api/v1/health', timeout=4).status != 200)"]
      interval: 15s
      timeout: 5s
      start_period: 60s
      retries: 3

  app-lite:
    <<: *image
    profiles: ["lite"]
    command: ["xcski", "serve", "--host", "0.0.0.0", "--port", "8000"]
    environment:
      # No XCSKI_DATABASE_URL: SQLite at /data/xcski.db; no scheduler: the in-process pool.
      XCSKI_DATA_DIR: /data
      XCSKI_WORKERS: ${XCSKI_WORKERS:-1}
      XCSKI_ADMIN_EMAIL: ${XCSKI_ADMIN_EMAIL:-admin@xcski.local}
      XCSKI_ADMIN_PASSWORD: ${XCSKI_ADMIN_PASSWORD:-}
      XCSKI_TEAM_NAME: ${XCSKI_TEAM_NAME:-My team}
      XCSKI_MAX_UPLOAD_MB: ${XCSKI_MAX_UPLOAD_MB:-512}
      XCSKI_SESSION_HOURS: ${XCSKI_SESSION_HOURS:-12}
      XCSKI_LOG_LEVEL: ${XCSKI_LOG_LEVEL:-INFO}
      XCSKI_WEB_WORKERS: ${XCSKI_WEB_WORKERS:-2}
    ports:
      - "${XCSKI_PUBLISH:-127.0.0.1:8000}:8000"
    volumes:
      - xcski-lite-data:/data
    healthcheck:
      test: ["CMD", "python", "-c", "import sys, urllib.request; sys.exit(urllib.request.urlopen('http://127.0.0.1:8000/api/v1/health', timeout=4).status != 200)"]
      interval: 15s
      timeout: 5s
      start_period: 60s
      retries: 3

volumes:
  xcski-pgdata: {}     # PostgreSQL cluster (back up with pg_dump, see README)
  xcski-data: {}       # uploads/ (original files), results/ (job arrays), tmp/
  xcski-lite-data: {}  # the lite profile: xcski.db (SQLite) + uploads/ + results/
