# One image for every hushtune process (api, scheduler, worker); docker-compose.yml picks the command.
FROM python:3.11-slim
ENV PYTHONDONTWRITEBYTECODE=1 PYTHONUNBUFFERED=1 \
    NUMBA_NUM_THREADS=1 OMP_NUM_THREADS=1 OPENBLAS_NUM_THREADS=1 MKL_NUM_THREADS=1 \
    NUMBA_CACHE_DIR=/tmp/numba-cache
WORKDIR /app
COPY pyproject.toml README.md ./
COPY hushtune ./hushtune
COPY sim ./sim
COPY services ./services
COPY worker ./worker
COPY api ./api
COPY migrations ./migrations
RUN pip install --no-cache-dir --extra-index-url https://download.pytorch.org/whl/cpu . \
    && useradd --create-home hushtune
USER hushtune
# Compile the simulator into the image (NUMBA_CACHE_DIR), so no container compiles at start.
RUN python -m sim.compile
CMD ["hushtune", "--help"]
