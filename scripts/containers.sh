#!/usr/bin/env bash
# The compose stack in containers, with podman and without any container registry (root).
#
#   scripts/containers.sh [build] [--rebuild] [ROLE...]
#       the images: Debian (debootstrap), Python, then each ROLE (default all):
#       runtime (perception, planner, safety, camera), controller, sim, viz, router
#   scripts/containers.sh up | down            the stack (profile sim) on podman's Docker API
#   scripts/containers.sh compose ARGS...      docker-compose with the local images
#   scripts/containers.sh podman ARGS...       podman with this script's settings
#   scripts/containers.sh test                 tests/containers (it builds what it runs)
#
# Existing images are kept unless --rebuild. Nothing in /etc changes: podman reads
# containers/containers.conf and containers/storage.conf. pip in a build reads the host's pip
# configuration, find-links and index folders and CA bundle, mounted read-only for the build.
set -euo pipefail
REPO=$(cd "$(dirname "$0")/.." && pwd)
HERE=$REPO/containers
STATE=${IR_CONTAINERS_STATE:-/var/tmp/intentreact-containers}
export CONTAINERS_CONF=$HERE/containers.conf CONTAINERS_STORAGE_CONF=$HERE/storage.conf
export DOCKER_HOST=unix://$STATE/podman.sock COMPOSE_PROJECT_NAME=intentreact
export COMPOSE_HTTP_TIMEOUT=${COMPOSE_HTTP_TIMEOUT:-600}  # a busy podman answers slowly
VERSION=$(sed -n 's/^version = "\(.*\)"/\1/p' "$REPO/pyproject.toml")
ZENOH=$(sed -n 's|^ *image: eclipse/zenoh:||p' "$REPO/docker-compose.yml")
DEBIAN=localhost/debian:bookworm
PYTHON=localhost/intentreact-python:3.11-bookworm
EXTRAS="runtime: controller:controller sim:sim viz:viz"  # role:EXTRAS
# netavark needs iptables for a network's firewall rules ("netavark: No such file or directory")
TOOLS="podman:podman runc:runc docker-compose:docker-compose debootstrap:debootstrap
  netavark:/usr/lib/podman/netavark aardvark-dns:/usr/lib/podman/aardvark-dns iptables:iptables"
REBUILD=0

die() {
  echo "containers: $*" >&2
  exit 1
}
say() { echo "containers: $*"; }

need_tools() {
  [ "$(id -u)" = 0 ] || die "needs root (rootful podman: overlay storage, networks, ports)"
  local missing="" t
  for t in $TOOLS; do
    command -v "${t#*:}" >/dev/null || missing="$missing ${t%%:*}"
  done
  [ -z "$missing" ] && return
  command -v apt-get >/dev/null || die "missing:$missing, and no apt-get to install them"
  say "installing$missing"
  # shellcheck disable=SC2086
  nice -n 19 apt-get install -y --no-install-recommends $missing >/dev/null ||
    { apt-get update >/dev/null && nice -n 19 apt-get install -y --no-install-recommends $missing >/dev/null; } ||
    die "could not apt-get install$missing"
}

have() { podman image exists "$1"; }

mirror() {
  # the Debian mirror apt already uses (one-line or deb822 sources)
  [ -n "${IR_DEBIAN_MIRROR:-}" ] && { echo "$IR_DEBIAN_MIRROR"; return; }
  # (a machine may lack any of these files: a missing one must not end the script under pipefail)
  { cat /etc/apt/sources.list /etc/apt/sources.list.d/*.list /etc/apt/sources.list.d/*.sources 2>/dev/null || true; } |
    grep -E '^(deb |URIs:)' | grep -oE '(https?|file)://[^ ]+' | grep -E '/debian/?$' | head -1 || true
}

debian_image() {
  local url rootfs=$STATE/rootfs
  url=$(mirror)
  [ -n "$url" ] || die "no Debian mirror in /etc/apt/sources.list*; set IR_DEBIAN_MIRROR"
  rm -rf "$rootfs"
  nice -n 19 debootstrap --variant=minbase bookworm "$rootfs" "$url" >"$STATE/debootstrap.log" 2>&1 ||
    die "debootstrap failed; see $STATE/debootstrap.log"
  rm -rf "$rootfs"/var/cache/apt/archives/*.deb "$rootfs"/var/lib/apt/lists/*
  tar -C "$rootfs" -c . | nice -n 19 podman import - "$DEBIAN" >/dev/null
  rm -rf "$rootfs"
}

pip_mounts() {
  # the host's pip configuration and the local folders it names (a file:// index's parent: its
  # links may point beside it), and the CA bundle for PIP_CERT
  local ca=${PIP_CERT:-/etc/ssl/certs/ca-certificates.crt} confs="" p last=/nowhere
  [ -f "$ca" ] || die "no CA bundle at $ca for pip (set PIP_CERT)"
  MOUNTS=(--volume "$ca:/run/host-ca.pem:ro" --build-arg PIP_CERT=/run/host-ca.pem)
  for p in /etc/pip.conf /etc/xdg/pip "$HOME/.config/pip" "$HOME/.pip" ${PIP_CONFIG_FILE:-}; do
    [ -e "$p" ] && confs="$confs $p"
  done
  # shellcheck disable=SC2086
  for p in $( (printf '%s\n' $confs; find $confs -type f -exec cat {} + 2>/dev/null; env | grep '^PIP_') |
    grep -oE '(file://)?/[^ ,"]+' | sed -E 's|^file://(.*)/[^/]+/?$|\1|' | sort -u); do
    case $p in "$last"/*) continue ;; esac  # inside a folder already mounted
    [ -e "$p" ] && [ "$p" != "$ca" ] && MOUNTS+=(--volume "$p:$p:ro") && last=$p
  done
}

build() {  # TAG FILE [ARGS...]: podman build unless TAG exists
  local tag=$1 file=$2 t0=$SECONDS log
  log=$STATE/build-$(basename "${1/:/-}").log
  shift 2
  if have "$tag" && [ "$REBUILD" = 0 ]; then
    say "$tag exists (--rebuild to build it again)"
    return
  fi
  say "building $tag"
  nice -n 19 podman build --pull=never --network=host --file "$file" --tag "$tag" \
    "${MOUNTS[@]}" "$@" "$REPO" >"$log" 2>&1 ||
    { tail -30 "$log" >&2; die "building $tag failed; see $log"; }
  say "built $tag in $((SECONDS - t0)) s"
}

build_all() {  # [ROLE...]
  local roles=${*:-runtime controller sim viz router}
  need_tools
  mkdir -p "$STATE"
  local t0=$SECONDS role e
  if have "$DEBIAN" && [ "$REBUILD" = 0 ]; then
    say "$DEBIAN exists (--rebuild to build it again)"
  else
    say "building $DEBIAN with debootstrap"
    debian_image
    say "built $DEBIAN in $((SECONDS - t0)) s"
  fi
  pip_mounts
  build "$PYTHON" "$HERE/python.Dockerfile" --build-arg "DEBIAN=$DEBIAN"
  for role in $roles; do
    if [ "$role" = router ]; then
      build "localhost/intentreact-router:$ZENOH" "$HERE/router.Dockerfile" \
        --build-arg "PYTHON=$PYTHON" --build-arg "ZENOH_VERSION=$ZENOH"
      continue
    fi
    e=$(printf '%s\n' $EXTRAS | sed -n "s/^$role://p")
    printf '%s\n' $EXTRAS | grep -q "^$role:" || die "unknown role $role"
    build "localhost/intentreact-$role:$VERSION" "$REPO/Dockerfile" \
      --build-arg "BASE=$PYTHON" --build-arg "EXTRAS=$e"
  done
  say "images ready in $((SECONDS - t0)) s:"
  podman images --filter reference='localhost/*' --format '  {{.Repository}}:{{.Tag}}  {{.Size}}'
}

service() {  # podman's Docker-compatible API for docker-compose, once
  mkdir -p "$STATE"
  if [ -f "$STATE/service.pid" ] && kill -0 "$(cat "$STATE/service.pid")" 2>/dev/null; then
    return
  fi
  rm -f "$STATE/podman.sock"
  nice -n 19 podman system service --time=0 "$DOCKER_HOST" >"$STATE/service.log" 2>&1 &
  echo $! >"$STATE/service.pid"
  for _ in $(seq 100); do
    [ -S "$STATE/podman.sock" ] && return
    sleep 0.1
  done
  die "podman system service did not start; see $STATE/service.log"
}

compose() {
  need_tools
  mkdir -p "$STATE"
  # restarts run `podman --storage-driver overlay container cleanup`: it must match the database
  podman --storage-driver overlay ps -q >/dev/null 2>"$STATE/check.log" ||
    die "podman refuses these settings: $(tail -1 "$STATE/check.log"). A podman database made" \
      "with other storage settings: remove its containers, then" \
      "/var/lib/containers/storage/libpod/bolt_state.db (images stay)"
  service
  nice -n 19 docker-compose -f "$REPO/docker-compose.yml" -f "$HERE/compose.local.yml" "$@"
}

down() {
  if [ -f "$STATE/service.pid" ] && kill -0 "$(cat "$STATE/service.pid")" 2>/dev/null; then
    compose --profile sim --profile viz --profile camera down --remove-orphans --timeout 5 || true
    kill "$(cat "$STATE/service.pid")"
    rm -f "$STATE/service.pid"
  fi
  # whatever compose could not reach: nothing of the project stays
  podman ps -aq --filter label=com.docker.compose.project="$COMPOSE_PROJECT_NAME" |
    xargs -r podman rm -f -t 5 >/dev/null
}

cmd=${1:-build}
[ $# -gt 0 ] && shift
case $cmd in
  build)
    [ "${1:-}" = --rebuild ] && REBUILD=1 && shift
    build_all "$@"
    ;;
  up)
    mkdir -p "$REPO/data"
    compose --profile sim up -d --no-build "$@"
    ;;
  down) down ;;
  compose) compose "$@" ;;
  podman) podman "$@" ;;
  test)
    py=${PY:-$REPO/.venv/bin/python}
    [ -x "$py" ] || die "no $py: make setup first (or set PY)"
    cd "$REPO" && MUJOCO_GL=${MUJOCO_GL:-egl} IR_CONTAINER_TEST=1 nice -n 19 "$py" -m pytest tests/containers -q -rs "$@"
    ;;
  *) die "unknown command $cmd (build [--rebuild] | up | down | compose ... | podman ... | test)" ;;
esac
