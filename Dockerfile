# The app's image: `pointandgo serve` as a user without privileges, with what serving needs
# and nothing else (no tests, docs, benchmarks or dev tools). docker-compose.yml runs it.
#
#   docker build -t pointandgo .
#
# The base: Debian bookworm's Python 3.11, the Python the project is tested on. A machine
# that reaches no image registry builds on a base of its own (dev.py test-deploy makes one
# from Debian's packages): --build-arg BASE=that-image.
ARG BASE=python:3.11-slim-bookworm

FROM ${BASE} AS build
# pip takes packages from deploy/wheels/ first (empty in the repository), then from PyPI.
# Where a build reaches no package index, fill deploy/wheels/ on the host
# (pip wheel -w deploy/wheels . "setuptools>=69,<81") and build with
# --build-arg PIP_NO_INDEX=1: pip reads PIP_* variables as its options.
ARG PIP_NO_INDEX=0
ENV PIP_FIND_LINKS=/wheels PIP_NO_CACHE_DIR=1 PIP_DISABLE_PIP_VERSION_CHECK=1
RUN python3 -m venv /opt/pointandgo
COPY deploy/wheels/ /wheels/
COPY pyproject.toml README.md LICENSE /src/
COPY controllers /src/controllers
COPY migrations /src/migrations
COPY scenes /src/scenes
COPY server /src/server
COPY study /src/study
COPY web /src/web
RUN /opt/pointandgo/bin/pip install --quiet /src

# A second stage, so that the wheels and the sources stay out of the image's layers.
FROM ${BASE}
# Pinocchio's wheel needs GCC's OpenMP runtime, which the slim base lacks; a base that has
# it (dev.py test-deploy's, whose build reaches no package mirror) needs no apt.
RUN dpkg-query -W libgomp1 > /dev/null 2>&1 || { apt-get update \
    && apt-get install -y --no-install-recommends libgomp1 && rm -rf /var/lib/apt/lists/*; }
RUN useradd --system --create-home --home-dir /home/pointandgo --shell /usr/sbin/nologin pointandgo
COPY --from=build /opt/pointandgo /opt/pointandgo
# POINTANDGO_HOST: the proxy reaches the app on the container's network, not on its loopback.
# POINTANDGO_ENVIRONMENT: the image is for serving others, so it refuses to start without a
# real secret key, and its sandbox is off, unless told otherwise.
ENV PATH=/opt/pointandgo/bin:$PATH PYTHONUNBUFFERED=1 POINTANDGO_HOST=0.0.0.0 \
    POINTANDGO_ENVIRONMENT=production
USER pointandgo
# The home holds nothing: no .env for the settings to read (they come from the environment).
WORKDIR /home/pointandgo
EXPOSE 8000
# Python's urllib, since the image has no curl. start-period: the server migrates and starts
# its fork server first.
HEALTHCHECK --interval=10s --timeout=5s --start-period=60s --retries=3 CMD \
    python3 -c "import os, urllib.request; urllib.request.urlopen('http://127.0.0.1:' + os.environ.get('POINTANDGO_PORT', '8000') + '/healthz', timeout=4)"
CMD ["pointandgo", "serve"]
