# One image recipe for every IntentReact service; the command picks the service and the
# EXTRAS build argument what it carries: the runtime base alone serves perception and safety,
# `controller` adds torch, `sim` adds MuJoCo, `all` is everything (the default).
FROM python:3.11-slim-bookworm

ARG EXTRAS=all
RUN apt-get update \
 && apt-get install -y --no-install-recommends libegl1 libegl-mesa0 libgl1-mesa-dri libosmesa6 \
 && rm -rf /var/lib/apt/lists/*

WORKDIR /app
# torch is pinned and installed first (only where an extra needs it); set PIP_EXTRA_INDEX_URL
# at build time to a CPU wheel index if your registry would otherwise resolve a CUDA build.
ARG PIP_EXTRA_INDEX_URL=
RUN case ",${EXTRAS}," in *,all,*|*,controller,*|*,train,*|*,eval,*) \
      pip install --no-cache-dir "torch==2.13.0";; esac
COPY pyproject.toml README.md ./
COPY shared ./shared
COPY services ./services
COPY training ./training
COPY evaluation ./evaluation
COPY intentreact ./intentreact
COPY weights ./weights
RUN pip install --no-cache-dir ".[${EXTRAS}]"

ENV MUJOCO_GL=egl PYTHONUNBUFFERED=1
CMD ["intentreact", "--help"]
