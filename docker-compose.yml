# The multi-machine deployment: API, scalable workers, Redis and PostgreSQL.
#   docker compose up -d --build
#   docker compose up -d --scale worker=4
# Set METASKILL_API_TOKEN in the environment (or an .env file): the API refuses to start without
# it (it listens on 0.0.0.0) unless METASKILL_ALLOW_ANONYMOUS=1 is set on purpose.
# METASKILL_READ_TOKEN protects reads (jobs, domains, pictures, the web UI) too.
x-metaskill-env: &metaskill-env
  DATABASE_URL: postgresql+psycopg://metaskill:metaskill@postgres:5432/metaskill
  REDIS_URL: redis://redis:6379/0
  METASKILL_API_TOKEN: ${METASKILL_API_TOKEN:-}
  METASKILL_READ_TOKEN: ${METASKILL_READ_TOKEN:-}
  METASKILL_ALLOW_ANONYMOUS: ${METASKILL_ALLOW_ANONYMOUS:-0}
  METASKILL_SHUTDOWN_GRACE_S: ${METASKILL_SHUTDOWN_GRACE_S:-30}
  METASKILL_DATA_DIR: /home/metaskill/data

services:
  postgres:
    image: postgres:16
    environment:
      POSTGRES_USER: metaskill
      POSTGRES_PASSWORD: metaskill
      POSTGRES_DB: metaskill
    volumes:
      - pgdata:/var/lib/postgresql/data
    healthcheck:
      test: ["CMD-SHELL", "pg_isready -U metaskill -d metaskill"]
      interval: 5s
      timeout: 3s
      retries: 20
    restart: unless-stopped

  redis:
    image: redis:7
    command: ["redis-server", "--appendonly", "yes"]
    volumes:
      - redisdata:/data
    healthcheck:
      test: ["CMD", "redis-cli", "ping"]
      interval: 5s
      timeout: 3s
      retries: 20
    restart: unless-stopped

  api:
    build: .
    image: metaskill:latest
    # Runs the migrations, then serves (or refuses to, without a token: see the top); the
    # workers are the `worker` service.
    command: ["metaskill", "serve", "--host", "0.0.0.0", "--port", "8000", "--workers", "0",
              "--api-workers", "2"]
    environment: *metaskill-env
    ports:
      - "8000:8000"
    volumes:
      - data:/home/metaskill/data
    depends_on:
      postgres:
        condition: service_healthy
      redis:
        condition: service_healthy
    healthcheck:
      test: ["CMD", "python", "-c",
             "import urllib.request; urllib.request.urlopen('http://127.0.0.1:8000/health', timeout=3)"]
      interval: 10s
      timeout: 5s
      retries: 10
      start_period: 20s
    restart: unless-stopped

  worker:
    image: metaskill:latest
    command: ["metaskill", "worker"]
    environment: *metaskill-env
    volumes:
      - data:/home/metaskill/data
    depends_on:
      api:
        condition: service_healthy
    deploy:
      replicas: 2
    healthcheck:
      # A worker re-adds itself to the alive set at every heartbeat (every 5 s): healthy while
      # some worker's last heartbeat is at most 15 s old (what /health counts).
      test: ["CMD", "python", "-c",
             "import os, time, redis; c = redis.Redis.from_url(os.environ['REDIS_URL']); assert c.zcount('metaskill:workers:alive', time.time(), '+inf') > 0"]
      interval: 15s
      timeout: 5s
      retries: 5
    stop_grace_period: 60s
    restart: unless-stopped

volumes:
  pgdata:
  redisdata:
  data:
