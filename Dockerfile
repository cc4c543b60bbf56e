# metaskill: the API and the workers (same image; the command differs).
FROM python:3.11-slim

ENV PYTHONDONTWRITEBYTECODE=1 PYTHONUNBUFFERED=1 PIP_NO_CACHE_DIR=1
RUN apt-get update && apt-get install -y --no-install-recommends libgomp1 \
    && rm -rf /var/lib/apt/lists/*
RUN useradd --create-home --uid 1000 metaskill
WORKDIR /app
COPY pyproject.toml README.md LICENSE ./
COPY app ./app
COPY domains_store ./domains_store
COPY metaskill ./metaskill
COPY scenarios ./scenarios
COPY workers ./workers
RUN pip install .
USER metaskill
RUN mkdir -p /home/metaskill/data
VOLUME ["/home/metaskill/data"]
EXPOSE 8000
# The embedded default; docker-compose.yml passes DATABASE_URL/REDIS_URL and runs workers apart.
CMD ["metaskill", "serve", "--host", "0.0.0.0", "--port", "8000", "--data-dir", "/home/metaskill/data"]
