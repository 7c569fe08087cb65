# One image recipe for every IntentReact service; the command picks the service and the
# EXTRAS build argument what it carries: empty, the runtime base alone (perception, planner,
# safety, camera), `controller` adds torch, `sim` adds MuJoCo, `all` is everything (the default).
# BASE is any Python 3.11 image (scripts/containers.sh builds one without a registry).
ARG BASE=python:3.11-slim-bookworm
FROM ${BASE}

WORKDIR /app
# Set PIP_EXTRA_INDEX_URL at build time to a CPU wheel index if your registry would otherwise
# resolve a CUDA build of torch. PIP_CERT: a CA bundle mounted for the build only.
ARG PIP_EXTRA_INDEX_URL=
ARG PIP_CERT
# The runtime base and the code come first, shared by every EXTRAS variant: building several
# variants adds only their extras' layers.
COPY pyproject.toml README.md ./
RUN pip install --no-cache-dir . && pip uninstall -y intentreact
# the packages and weights (.dockerignore leaves out tests, docs and the rest)
COPY . ./
RUN pip install --no-cache-dir --no-deps .

ARG EXTRAS=all
# EGL/OSMesa for MuJoCo's offscreen rendering, only where the simulator is
RUN case ",${EXTRAS}," in *,all,*|*,sim,*|*,train,*|*,eval,*) \
      apt-get update \
      && apt-get install -y --no-install-recommends libegl1 libegl-mesa0 libgl1-mesa-dri libosmesa6 \
      && rm -rf /var/lib/apt/lists/*;; esac
# torch is pinned and installed on its own (only where an extra needs it)
RUN case ",${EXTRAS}," in *,all,*|*,controller,*|*,train,*|*,eval,*) \
      pip install --no-cache-dir "torch==2.13.0";; esac
RUN [ -z "${EXTRAS}" ] || pip install --no-cache-dir ".[${EXTRAS}]"

ENV MUJOCO_GL=egl PYTHONUNBUFFERED=1
CMD ["intentreact", "--help"]
