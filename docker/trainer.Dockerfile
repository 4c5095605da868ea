# syntax=docker/dockerfile:1
#
# Trainer image: Python 3.11 with the uavsim client package and its torch
# extra (torch, torchrl, tensordict), for `python -m uavsim.train`.
#
#   docker build -f docker/trainer.Dockerfile -t uavsim-trainer .      # from the repo root
#   docker run --rm -e UAVSIM_ADDRESS=host.docker.internal:50051 uavsim-trainer \
#       python -m uavsim.train --help
#
# TORCH_INDEX_URL picks the torch wheels: the CPU-only index by default (a
# ~200 MB wheel instead of the CUDA one); pass
# --build-arg TORCH_INDEX_URL=https://download.pytorch.org/whl/cu124 (or
# "" for PyPI's default CUDA build) for GPU trainers.

FROM python:3.11-slim

ARG TORCH_INDEX_URL=https://download.pytorch.org/whl/cpu
ARG UID=10001
ARG GID=10001

ENV PYTHONUNBUFFERED=1 \
    PYTHONDONTWRITEBYTECODE=1 \
    PIP_NO_CACHE_DIR=1 \
    PIP_DISABLE_PIP_VERSION_CHECK=1 \
    PIP_ROOT_USER_ACTION=ignore

# --- dependency layer: only pyproject.toml, so editing the package's code
#     does not reinstall torch ---
WORKDIR /src/clients/python
COPY clients/python/pyproject.toml ./
RUN set -eux; \
    python -c "import tomllib; p = tomllib.load(open('pyproject.toml', 'rb'))['project']; \
print('\n'.join(p['dependencies'] + p['optional-dependencies']['torch']))" > /tmp/requirements.txt; \
    if [ -n "${TORCH_INDEX_URL}" ]; then pip install --index-url "${TORCH_INDEX_URL}" torch; fi; \
    pip install -r /tmp/requirements.txt; \
    rm /tmp/requirements.txt

# --- the package itself ---
COPY clients/python/ ./
RUN set -eux; \
    pip install './[torch]'; \
    rm -rf /src/clients/python/build; \
    python -c "import uavsim, uavsim.torchrl, torch; print('uavsim', uavsim.__file__, 'torch', torch.__version__)"

COPY --chmod=0755 docker/selfplay_session.py /usr/local/bin/uavsim-selfplay-session

# Unprivileged user with a home (torch and matplotlib write caches there);
# /results and /run/uavsim are the compose file's volumes, owned by the user
# so that fresh named volumes inherit the ownership.
RUN set -eux; \
    groupadd --gid "${GID}" trainer; \
    useradd --uid "${UID}" --gid "${GID}" --create-home --home-dir /home/trainer --shell /bin/sh trainer; \
    install -d -o "${UID}" -g "${GID}" /results /run/uavsim

USER 10001:10001
WORKDIR /results
CMD ["python", "-m", "uavsim.train", "--help"]
