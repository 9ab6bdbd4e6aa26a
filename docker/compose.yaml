# One-command deployment: docker compose -f docker/compose.yaml up --build
# Runs and the job store live in the named volume "runs"; the instructor token is printed at
# start (or set SEDLAB_INSTRUCTOR_TOKEN).
services:
  sedlab:
    build:
      context: ..
      dockerfile: docker/Dockerfile
    image: sedlab:latest
    ports:
      - "127.0.0.1:8000:8000"
    environment:
      SEDLAB_INSTRUCTOR_TOKEN: ${SEDLAB_INSTRUCTOR_TOKEN:-}
    volumes:
      - runs:/var/lib/sedlab/var
    # Open MPI's shared-memory transport between ranks needs more than Docker's 64 MB default.
    shm_size: "1gb"
    healthcheck:
      test:
        - CMD
        - /opt/sedlab/.venv/bin/python
        - -c
        - "import urllib.request; urllib.request.urlopen('http://127.0.0.1:8000/api/limits', timeout=3)"
      interval: 30s
      timeout: 5s
      start_period: 20s
      retries: 3
    restart: unless-stopped

volumes:
  runs: {}
