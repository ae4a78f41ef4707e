# Vascular Parkour service: `parkour serve` on the simulated rig by default.
#   docker compose up            (see docker-compose.yml: token, data volume, device passthrough)
# The dashboard's vendored assets (uPlot, Swagger UI), pinned by package-lock.json.
FROM node:20-slim AS assets
WORKDIR /frontend
COPY frontend/package.json frontend/package-lock.json frontend/build.sh ./
RUN ./build.sh

FROM python:3.11-slim

ENV PYTHONDONTWRITEBYTECODE=1 \
    PYTHONUNBUFFERED=1 \
    PIP_NO_CACHE_DIR=1 \
    PARKOUR_DATA_DIR=/data \
    PARKOUR_FRONTEND_DIR=/app/frontend \
    PARKOUR_HOST=0.0.0.0 \
    PARKOUR_PORT=8000 \
    PARKOUR_RIG=sim

WORKDIR /app
# The service needs no torch: training (the [train] extra) is not in the image.
COPY pyproject.toml README.md ./
COPY planners ./planners
COPY models ./models
COPY hardware ./hardware
COPY backend ./backend
COPY frontend ./frontend
COPY --from=assets /frontend/vendor ./frontend/vendor
RUN pip install . \
    && useradd --create-home --groups dialout,video parkour \
    && mkdir -p /data && chown parkour /data

USER parkour
VOLUME ["/data"]
EXPOSE 8000
HEALTHCHECK --interval=30s --timeout=5s --start-period=60s \
    CMD python -c "import urllib.request; urllib.request.urlopen('http://127.0.0.1:8000/api/state', timeout=4)"
# The container listens on 0.0.0.0, which the service refuses without PARKOUR_TOKEN.
CMD ["parkour", "serve"]
