# syntax=docker/dockerfile:1
# XC Ski Lab image: the web app (`xcski serve`), the Dask scheduler and the Dask workers all run from
# this one image, so workers import exactly the `xcski` the app ships (docker-compose.yml).
#
# Two stages: `build` creates a virtualenv with the pinned dependencies (wheels only, no compiler in the
# final image); `runtime` copies the venv and the source tree and runs as an unprivileged user.
# The package is installed in editable mode at /app/backend because the app serves ../frontend
# relative to its own source (backend/xcski/api/app.py), so both stages keep the same /app layout.

ARG PYTHON_IMAGE=python:3.11.11-slim-bookworm

FROM ${PYTHON_IMAGE} AS build
ENV PIP_NO_CACHE_DIR=1 PIP_DISABLE_PIP_VERSION_CHECK=1 PYTHONDONTWRITEBYTECODE=1
RUN python -m venv /opt/venv
ENV PATH=/opt/venv/bin:$PATH
WORKDIR /app
# Dependencies first, in their own layer: a code change does not reinstall numpy, numba, ...
COPY backend/pyproject.toml backend/pyproject.toml
RUN python -c "import tomllib; p = tomllib.load(open('backend/pyproject.toml', 'rb'))['project']; \
print('\n'.join(p['dependencies'] + p['optional-dependencies']['scale']))" > /tmp/requirements.txt \
 && pip install --only-binary=:all: -r /tmp/requirements.txt
COPY backend backend
RUN pip install --no-deps -e "backend[scale]" --config-settings editable_mode=compat

FROM ${PYTHON_IMAGE} AS runtime
ARG UID=10001
RUN groupadd --system --gid ${UID} xcski \
 && useradd --system --uid ${UID} --gid xcski --home-dir /home/xcski --create-home --shell /usr/sbin/nologin xcski \
 && mkdir -p /data \
 && chown xcski:xcski /data
COPY --from=build /opt/venv /opt/venv
COPY --from=build /app /app
COPY frontend /app/frontend
ENV PATH=/opt/venv/bin:$PATH \
    PYTHONUNBUFFERED=1 \
    XCSKI_DATA_DIR=/data \
    XCSKI_HOST=0.0.0.0 \
    XCSKI_PORT=8000 \
    XDG_CACHE_HOME=/home/xcski/.cache
WORKDIR /home/xcski
USER xcski
VOLUME ["/data"]
EXPOSE 8000 8786
HEALTHCHECK --interval=15s --timeout=5s --start-period=60s --retries=3 \
  CMD ["python", "-c", "import sys, urllib.request; sys.exit(urllib.request.urlopen('http://127.0.0.1:8000/api/v1/health', timeout=4).status != 200)"]
CMD ["xcski", "serve"]
