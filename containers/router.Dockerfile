# A Zenoh router from the eclipse-zenoh wheel, for where the eclipse/zenoh image cannot be
# pulled: it takes the same arguments docker-compose.yml gives zenohd.
ARG PYTHON=localhost/intentreact-python:3.11-bookworm
FROM ${PYTHON}
ARG ZENOH_VERSION
ARG PIP_CERT
RUN pip install --no-cache-dir "eclipse-zenoh==${ZENOH_VERSION}"
COPY containers/zenohd.py /zenohd.py
ENTRYPOINT ["python", "/zenohd.py"]
