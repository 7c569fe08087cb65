"""Thin Zenoh wrapper that speaks `shared.messages`: a session from typed settings,
publishers/subscribers under the robot's key prefix, latest-wins ring channels, liveliness."""

from __future__ import annotations

import json
import time
from collections.abc import Callable
from pathlib import Path
from typing import Literal

import zenoh
import zenoh.shm
from pydantic import Field, SecretStr, field_validator, model_validator
from pydantic_settings import BaseSettings, SettingsConfigDict

from shared import clock, codec, keys, security
from shared.messages import Message


def check_endpoints(v: list[str]) -> list[str]:
    for e in v:
        if "/" not in e:
            raise ValueError(f"endpoint {e!r} must look like tcp/HOST:PORT or tls/HOST:PORT")
    return v


class BusSettings(BaseSettings):
    """Connection settings common to every process (env prefix `IR_`, e.g. IR_CONNECT)."""

    model_config = SettingsConfigDict(env_prefix="IR_", extra="ignore")

    robot_id: str = "robot0"
    mode: Literal["client", "peer", "router"] = "client"
    connect: list[str] = ["tcp/127.0.0.1:7447"]
    listen: list[str] = []
    multicast_scouting: bool = False
    lease_ms: int = 1000  # a hung peer's liveliness goes within ~1 s instead of the 10 s default
    connect_timeout_ms: int = -1  # -1: wait for a router that is not up yet
    # Per-process shared-memory pool for payloads >= 64 KiB (see ShmWriter); 0 turns it off
    # (e.g. a container whose small /dev/shm cannot hold it); zenoh then copies as usual.
    shm_pool_bytes: int = Field(16 * 1024 * 1024, ge=0)
    # zenoh's own shared memory for payloads from 3 KB up to the pool's 64 KiB: a pool of this
    # size per session; 0 (the default) turns it off and those payloads go over the socket.
    # A receiver keeps every sender's pool mapped for good, also after the sender exits, so
    # each restart of a sender would cost each of its receivers the whole pool again.
    shm_transport_bytes: int = Field(0, ge=0)
    # Authentication (shared.security): the identity this process presents to the router,
    # with its password from a file (IR_PASSWORD_FILE) or the environment (IR_PASSWORD).
    user: str = ""
    password_file: str = ""
    password: SecretStr = SecretStr("")
    # TLS for tls/ endpoints: the CA that signed the routers' certificates; a certificate and
    # key of this process's own (routers: served on tls/ listeners and shown when linking);
    # tls_mtls: mutual TLS (router-to-router links): listeners demand a client certificate
    # and connections show this one; both ends of a link set it.
    tls_ca: str = ""
    tls_cert: str = ""
    tls_key: str = ""
    tls_mtls: bool = False

    @field_validator("robot_id")
    @classmethod
    def _robot_id(cls, v: str) -> str:
        keys.prefix(v)  # raises naming the bad id
        return v

    @field_validator("connect", "listen")
    @classmethod
    def _endpoints(cls, v: list[str]) -> list[str]:
        return check_endpoints(v)

    @model_validator(mode="after")
    def _security(self) -> BusSettings:
        if self.user:
            keys.health(self.user)  # the service-name rule; raises naming the bad name
        if bool(self.tls_cert) != bool(self.tls_key):
            raise ValueError(
                f"IR_TLS_CERT={self.tls_cert!r} and IR_TLS_KEY={self.tls_key!r}: give both or "
                "neither"
            )
        tls = [e for e in self.connect + self.listen if e.startswith("tls/")]
        if tls and not self.tls_ca:
            raise ValueError(f"tls endpoints {tls} need IR_TLS_CA (the CA certificate file)")
        for name in ("tls_ca", "tls_cert", "tls_key", "password_file"):
            path = getattr(self, name)
            if path and not Path(path).is_file():
                raise ValueError(f"IR_{name.upper()}={path!r}: no such file")
        return self

    def secret(self) -> str:
        """This identity's password (file first, then IR_PASSWORD); '' without a user."""
        if not self.user:
            return ""
        if self.password_file:
            return security.read_password(self.password_file)
        pw = self.password.get_secret_value()
        if not pw:
            raise ValueError(f"IR_USER={self.user!r} needs IR_PASSWORD_FILE or IR_PASSWORD")
        return pw


def zenoh_config(s: BusSettings) -> zenoh.Config:
    c = zenoh.Config()
    c.insert_json5("mode", json.dumps(s.mode))
    c.insert_json5("connect/endpoints", json.dumps(s.connect))
    c.insert_json5("listen/endpoints", json.dumps(s.listen))
    c.insert_json5("scouting/multicast/enabled", json.dumps(s.multicast_scouting))
    c.insert_json5("transport/link/tx/lease", json.dumps(s.lease_ms))
    shm = "transport/shared_memory/transport_optimization/"
    c.insert_json5(shm + "enabled", json.dumps(s.shm_transport_bytes > 0))
    if s.shm_transport_bytes > 0:
        c.insert_json5(shm + "pool_size", json.dumps(s.shm_transport_bytes))
    if s.mode != "router":
        c.insert_json5("connect/timeout_ms", json.dumps(s.connect_timeout_ms))
    if s.user:
        c.insert_json5("transport/auth/usrpwd/user", json.dumps(s.user))
        c.insert_json5("transport/auth/usrpwd/password", json.dumps(s.secret()))
    tls = "transport/link/tls/"
    if s.tls_ca:
        c.insert_json5(tls + "root_ca_certificate", json.dumps(s.tls_ca))
    if s.tls_cert:
        for side in ("listen", "connect"):
            c.insert_json5(f"{tls}{side}_certificate", json.dumps(s.tls_cert))
            c.insert_json5(f"{tls}{side}_private_key", json.dumps(s.tls_key))
    if s.tls_mtls:
        c.insert_json5(tls + "enable_mtls", "true")
    return c


def payload_bytes(payload: zenoh.ZBytes) -> bytes:
    """The sample's bytes (one copy; zenoh buffers expose no buffer protocol). A payload in
    shared memory is read through `ZShm`, ~30% faster than `ZBytes.to_bytes` at 1 MB."""
    shm = payload.as_shm()
    return payload.to_bytes() if shm is None else bytes(shm)


SHM_MIN_BYTES = 64 * 1024  # below this a shared-memory chunk saves nothing measurable


class ShmWriter:
    """Copies a large outgoing payload once, into this process's shared-memory pool; zenoh
    then hands the chunk itself to same-host receivers (and copies it for remote ones).
    `put(bytes)` copies twice (into a Rust buffer, then into zenoh's own pool): measured at
    1 MB ~150 us against ~200 us per put. Falls back to plain bytes when no pool can be had
    (no usable /dev/shm) or the pool is full (receivers still hold every chunk)."""

    def __init__(self, pool_bytes: int) -> None:
        self._pool_bytes = pool_bytes
        self._provider: zenoh.shm.ShmProvider | None = None  # made on the first large put
        self._disabled = pool_bytes <= 0

    def wrap(self, payload: bytes) -> bytes | zenoh.shm.ZShmMut:
        n = len(payload)
        if n < SHM_MIN_BYTES or n > self._pool_bytes or self._disabled:
            return payload
        if self._provider is None:
            try:
                self._provider = zenoh.shm.ShmProvider.default_backend(self._pool_bytes)
            except Exception:  # the binding reports a missing/too small /dev/shm variously
                self._disabled = True  # plain bytes from now on
                return payload
        try:
            buf = self._provider.alloc(n, zenoh.shm.GarbageCollect())
        except zenoh.ZError:  # pool full: every chunk still held by a receiver
            return payload
        buf[0:n] = payload
        return buf


class Channel:
    """A latest-wins (ring) subscription that decodes on receive."""

    def __init__(self, sub: zenoh.Subscriber, expected: type[Message] | None) -> None:
        self._sub = sub
        self._expected = expected

    def try_recv(self) -> Message | None:
        sample = self._sub.try_recv()
        if sample is None:
            return None
        return codec.decode(payload_bytes(sample.payload), self._expected)

    def recv(self, timeout: float) -> Message | None:
        """Poll until a message arrives or `timeout` seconds pass."""
        deadline = time.monotonic() + timeout
        while True:
            msg = self.try_recv()
            if msg is not None or time.monotonic() >= deadline:
                return msg
            time.sleep(0.002)

    def close(self) -> None:
        self._sub.undeclare()


def open_or_exit(settings: BusSettings) -> Bus:
    """A session for a command-line tool: on failure, exit with what to check (no router,
    or a router with authentication that refused these credentials)."""
    try:
        return Bus(settings)
    except Exception as e:  # zenoh raises its own ZError when no router answers
        who = (
            f"as user {settings.user!r} (wrong password, or not in the router's users file?)"
            if settings.user
            else "(a router with authentication also refuses sessions without IR_USER)"
        )
        raise SystemExit(
            f"no router at {', '.join(settings.connect)} accepted a session {who}: {e}. "
            "Start one with 'intentreact up'."
        ) from e


class Bus:
    """One Zenoh session for one robot. Keep the returned handles: Zenoh undeclares
    subscribers and tokens when they are garbage-collected."""

    def __init__(self, settings: BusSettings | None = None, remote_only: bool = False) -> None:
        """`remote_only`: publications go to other sessions only (a process that hands its
        own messages over in memory must not hear them again from Zenoh)."""
        self.settings = settings or BusSettings()
        self._destination = zenoh.Locality.REMOTE if remote_only else zenoh.Locality.ANY
        self.robot_id = self.settings.robot_id
        self.session = zenoh.open(zenoh_config(self.settings))
        self._publishers: dict[str, zenoh.Publisher] = {}
        self._shm = ShmWriter(self.settings.shm_pool_bytes)

    def key(self, suffix: str) -> str:
        return keys.full(self.robot_id, suffix)

    def publish(self, suffix: str, msg: Message) -> bytes:
        """Encode and publish; sets `sent`. Frames use BLOCK congestion control so a large
        fragmented message is never silently dropped."""
        pub = self._publishers.get(suffix)
        if pub is None:
            pub = self.session.declare_publisher(
                self.key(suffix),
                congestion_control=zenoh.CongestionControl.BLOCK,
                allowed_destination=self._destination,
            )
            self._publishers[suffix] = pub
        msg.robot_id = self.robot_id
        msg.sent = clock.now()
        payload = codec.encode(msg)
        pub.put(self._shm.wrap(payload))
        return payload

    def put_raw(self, suffix: str, payload: bytes) -> None:
        self.session.put(self.key(suffix), payload)

    def subscribe(self, suffix: str, callback: Callable[[str, bytes], None]) -> zenoh.Subscriber:
        """Raw callback subscription: callback(key_suffix, payload bytes)."""

        def on_sample(sample: zenoh.Sample) -> None:
            key = keys.suffix_of(self.robot_id, str(sample.key_expr))
            callback(key, payload_bytes(sample.payload))

        return self.session.declare_subscriber(self.key(suffix), on_sample)

    def listen(self, suffix: str, callback: Callable[[bytes], None]) -> zenoh.Subscriber:
        """The leanest subscription, for one fixed key: callback(payload bytes), with no key
        parsing on zenoh's thread. (The copy stays on that thread: made later, on the thread
        that decodes, a 1 MB payload's fresh allocation page-faults and costs ~10x more.)"""
        return self.session.declare_subscriber(
            self.key(suffix), lambda sample: callback(payload_bytes(sample.payload))
        )

    def channel(self, suffix: str, expected: type[Message] | None = None, size: int = 1) -> Channel:
        """Latest-wins channel keeping the newest `size` samples."""
        sub = self.session.declare_subscriber(self.key(suffix), zenoh.handlers.RingChannel(size))
        return Channel(sub, expected)

    def token(self, suffix: str) -> zenoh.LivelinessToken:
        return self.session.liveliness().declare_token(self.key(suffix))

    def watch(self, suffix: str, callback: Callable[[str, bool], None]) -> zenoh.Subscriber:
        """Liveliness changes under `suffix` (wildcards allowed): callback(suffix, alive)."""

        def on_sample(sample: zenoh.Sample) -> None:
            alive = sample.kind == zenoh.SampleKind.PUT
            callback(keys.suffix_of(self.robot_id, str(sample.key_expr)), alive)

        return self.session.liveliness().declare_subscriber(
            self.key(suffix), on_sample, history=True
        )

    def alive(self, suffix: str, timeout: float = 1.0) -> list[str]:
        """Suffixes of live tokens matching `suffix` (e.g. 'health/*')."""
        replies = self.session.liveliness().get(self.key(suffix), timeout=timeout)
        out = []
        for r in replies:
            if r.ok is not None:
                out.append(keys.suffix_of(self.robot_id, str(r.ok.key_expr)))
        return sorted(out)

    def fleet_alive(self, suffix: str, timeout: float = 1.0) -> list[tuple[str, str]]:
        """(robot id, suffix) of live tokens matching `suffix` for every robot on the router."""
        replies = self.session.liveliness().get(keys.fleet(suffix), timeout=timeout)
        return sorted(keys.split(str(r.ok.key_expr)) for r in replies if r.ok is not None)

    def fleet_channel(
        self, suffix: str, expected: type[Message] | None = None, size: int = 1
    ) -> Channel:
        """`channel` over every robot: the messages carry their robot id."""
        sub = self.session.declare_subscriber(keys.fleet(suffix), zenoh.handlers.RingChannel(size))
        return Channel(sub, expected)

    def close(self) -> None:
        for p in self._publishers.values():
            p.undeclare()
        self._publishers.clear()
        if not self.session.is_closed():
            self.session.close()

    def __enter__(self) -> Bus:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
