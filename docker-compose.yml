# hushtune, distributed: PostgreSQL + Redis + scheduler + a scalable Celery worker fleet + the API.
#   docker compose up -d --scale worker=4
# Workers get only the broker URL (no database credentials). The scheduler and the API
# apply the migrations on start (`hushtune db upgrade` is idempotent) and refuse unknown schemas.
name: hushtune

x-app: &app
  build: .
  image: hushtune:latest
  restart: unless-stopped
  environment: &app-env
    HUSHTUNE_DATABASE_URL: postgresql://hushtune:hushtune@postgres:5432/hushtune
    HUSHTUNE_EXECUTOR: celery
    HUSHTUNE_BROKER_URL: redis://redis:6379/0

services:
  postgres:
    image: postgres:15
    restart: unless-stopped
    environment:
      POSTGRES_USER: hushtune
      POSTGRES_PASSWORD: hushtune
      POSTGRES_DB: hushtune
    volumes:
      - pgdata:/var/lib/postgresql/data
    healthcheck:
      test: ["CMD-SHELL", "pg_isready -U hushtune -d hushtune"]
      interval: 5s
      timeout: 3s
      retries: 20

  redis:
    image: redis:7
    restart: unless-stopped
    # Broker and result backend; tasks survive a Redis restart through the scheduler's re-dispatch,
    # so persistence is optional (append-only on here for faster recovery).
    command: ["redis-server", "--appendonly", "yes"]
    volumes:
      - redisdata:/data
    healthcheck:
      test: ["CMD", "redis-cli", "ping"]
      interval: 5s
      timeout: 3s
      retries: 20

  scheduler:
    <<: *app
    command: ["sh", "-c", "hushtune db upgrade && exec hushtune scheduler"]
    depends_on:
      postgres: {condition: service_healthy}
      redis: {condition: service_healthy}
    healthcheck:
      test: ["CMD", "hushtune", "db", "current"]
      interval: 30s
      timeout: 10s
      retries: 3

  worker:
    <<: *app
    environment:
      HUSHTUNE_BROKER_URL: redis://redis:6379/0
    command: ["hushtune", "worker", "--concurrency", "1"]
    stop_signal: SIGTERM
    stop_grace_period: 5m  # drain: running batches finish and are acknowledged
    depends_on:
      redis: {condition: service_healthy}
    healthcheck:
      test: ["CMD", "celery", "-A", "worker.app", "inspect", "ping", "--timeout", "5"]
      interval: 30s
      timeout: 15s
      retries: 3

  api:
    <<: *app
    environment:
      <<: *app-env
      HUSHTUNE_HOST: 0.0.0.0
      HUSHTUNE_PORT: "8000"
    command: ["sh", "-c", "hushtune db upgrade && exec hushtune serve --host 0.0.0.0 --port 8000"]
    ports:
      - "127.0.0.1:8000:8000"
    depends_on:
      postgres: {condition: service_healthy}
      redis: {condition: service_healthy}
    healthcheck:
      test: ["CMD", "python", "-c", "import urllib.request; urllib.request.urlopen('http://127.0.0.1:8000/api/v1/health', timeout=5)"]
      interval: 15s
      timeout: 10s
      retries: 5

volumes:
  pgdata:
  redisdata:
