# The Python base every IntentReact image starts from, built on the debootstrapped Debian image
# (no registry needed): Debian's python3 in a venv that is first on PATH.
ARG DEBIAN=localhost/debian:bookworm
FROM ${DEBIAN}
RUN apt-get update \
 && apt-get install -y --no-install-recommends python3 python3-venv \
 && rm -rf /var/lib/apt/lists/* \
 && python3 -m venv /opt/venv
ENV PATH=/opt/venv/bin:$PATH PYTHONDONTWRITEBYTECODE=1
