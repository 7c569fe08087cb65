# One image for every IntentReact service; the command picks the service.
FROM python:3.11-slim-bookworm

RUN apt-get update \
 && apt-get install -y --no-install-recommends libegl1 libegl-mesa0 libgl1-mesa-dri libosmesa6 \
 && rm -rf /var/lib/apt/lists/*

WORKDIR /app
# torch is pinned and installed first; set PIP_EXTRA_INDEX_URL at build time to a CPU wheel
# index if your registry would otherwise resolve a CUDA build.
ARG PIP_EXTRA_INDEX_URL=
RUN pip install --no-cache-dir "torch==2.13.0"
COPY pyproject.toml README.md ./
COPY shared ./shared
COPY services ./services
COPY weights ./weights
RUN pip install --no-cache-dir .

ENV MUJOCO_GL=egl PYTHONUNBUFFERED=1
CMD ["intentreact", "--help"]
