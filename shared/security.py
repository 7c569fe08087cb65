"""Who may publish what: Zenoh user/password identities, the router's access-control list and
the TLS certificates that link a robot's router to an offboard one.

Every process authenticates with a username (its service name, or an operator's name) and a
password read from a file; the router refuses sessions that do not. The access-control list
lets every authenticated identity use the robot's keys, except the privileged ones below,
which only their roles may publish. A linked router is trusted for what its own router has
already checked, but never for a privileged key whose only producers live on this host.

    intentreact credentials secrets/      # users.txt + one <user>.password each (mode 600)
    intentreact certs secrets/ --names robot,offboard   # ca.pem + <name>.pem/.key
"""

from __future__ import annotations

import os
import secrets
import shutil
import subprocess
from pathlib import Path

from shared import keys

OPERATOR = "operator"
# "base": a robot's base driver, the one that publishes its odometry on base/odom
SERVICES = (
    "perception",
    "planner",
    "controller",
    "safety",
    "sim",
    "camera",
    "base",
    "viz",
    "launcher",
)
# key suffix -> the roles that may publish it; every other identity is refused by the router
PRIVILEGED: dict[str, tuple[str, ...]] = {
    keys.CMD: ("safety",),
    keys.ODOM: ("sim", "base"),  # it moves the pose that perception and safety carry
    keys.intent("operator"): (OPERATOR,),
    keys.INTENT_SELECT: (OPERATOR,),
    keys.GOAL: (OPERATOR,),
    keys.TELEOP: (OPERATOR,),
    keys.SIM_RESET: (OPERATOR,),
}
USERS_FILE = "users.txt"
CA_FILE = "ca.pem"
_ALL_MESSAGES = [
    "put",
    "delete",
    "declare_subscriber",
    "query",
    "reply",
    "declare_queryable",
    "liveliness_token",
    "liveliness_query",
    "declare_liveliness_subscriber",
]


def password_path(secrets_dir: Path, user: str) -> Path:
    return Path(secrets_dir) / f"{user}.password"


def login(secrets_dir: Path | str | None, user: str) -> dict[str, str]:
    """BusSettings fields that make a session authenticate as `user` ({} without secrets)."""
    if not secrets_dir:
        return {}
    return {"user": user, "password_file": str(password_path(Path(secrets_dir), user))}


def login_env(secrets_dir: Path | str | None, user: str) -> dict[str, str]:
    """The same as the environment of a child process (IR_USER, IR_PASSWORD_FILE)."""
    return {f"IR_{k.upper()}": v for k, v in login(secrets_dir, user).items()}


def _private(path: Path, text: str) -> None:
    path.touch(mode=0o600, exist_ok=True)
    path.chmod(0o600)
    path.write_text(text)


def read_users(path: Path) -> dict[str, str]:
    """The router's dictionary: one `user:password` per line; blank lines and # comments
    are skipped. Raises naming the file and line of a malformed entry."""
    out: dict[str, str] = {}
    try:
        lines = Path(path).read_text().splitlines()
    except OSError as e:
        raise ValueError(f"cannot read the users file {path}: {e}") from e
    for n, line in enumerate(lines, 1):
        line = line.strip()
        if not line or line.startswith("#"):
            continue
        user, sep, pw = line.partition(":")
        if not sep or not user or not pw:
            raise ValueError(f"{path}:{n}: expected user:password, got {line.split(':')[0]!r}")
        keys.health(user)  # the same name rule as services: raises naming the bad name
        out[user] = pw
    return out


def make_credentials(secrets_dir: Path, users: list[str] | None = None) -> dict[str, str]:
    """Random passwords for `users` (default: every service, the operator and the two
    routers of a robot/offboard split), written as the router's users.txt and one
    <user>.password per identity, readable by the owner only. Existing passwords are kept,
    so re-running adds users without breaking running stacks."""
    d = Path(secrets_dir)
    d.mkdir(parents=True, exist_ok=True)
    wanted = list(users or (*SERVICES, OPERATOR, "robot", "offboard"))
    table = read_users(d / USERS_FILE) if (d / USERS_FILE).exists() else {}
    for u in wanted:
        keys.health(u)
        table.setdefault(u, secrets.token_urlsafe(18))
    _private(d / USERS_FILE, "".join(f"{u}:{p}\n" for u, p in table.items()))
    for u, p in table.items():
        _private(password_path(d, u), p + "\n")
    return table


def read_password(path: str | Path) -> str:
    try:
        pw = Path(path).read_text().strip()
    except OSError as e:
        raise ValueError(f"cannot read the password file {path}: {e}") from e
    if not pw:
        raise ValueError(f"password file {path} is empty")
    return pw


def _openssl(*args: str) -> None:
    exe = shutil.which("openssl")
    if exe is None:
        raise RuntimeError("openssl is not installed (Debian: apt-get install openssl)")
    r = subprocess.run([exe, *args], capture_output=True, text=True)
    if r.returncode != 0:
        raise RuntimeError(f"openssl {args[0]} failed: {r.stderr.strip()[-500:]}")


def make_certs(
    secrets_dir: Path, names: list[str], hosts: list[str] | None = None, days: int = 825
) -> list[Path]:
    """A private CA (kept: re-running issues new leaves from the same CA) and, per name, a
    P-256 key and a certificate whose common name is the name (the access-control list
    identifies a linked router by it), valid for `hosts` (default localhost, 127.0.0.1 and
    the name itself). Returns the certificate paths."""
    d = Path(secrets_dir)
    d.mkdir(parents=True, exist_ok=True)
    ca_key, ca = d / "ca.key", d / CA_FILE
    ec = ["-newkey", "ec", "-pkeyopt", "ec_paramgen_curve:P-256", "-nodes"]
    if not ca.exists():
        _openssl(
            "req", "-x509", *ec, "-keyout", str(ca_key), "-out", str(ca),
            "-days", str(days), "-subj", "/CN=intentreact-ca",
        )  # fmt: skip
    os.chmod(ca_key, 0o600)
    out = []
    for name in names:
        keys.health(name)
        sans = ["DNS:localhost", "IP:127.0.0.1", f"DNS:{name}", *(hosts or [])]
        key, csr, crt, ext = (d / f"{name}{s}" for s in (".key", ".csr", ".pem", ".ext"))
        ext.write_text("subjectAltName=" + ",".join(_san(h) for h in sans) + "\n")
        _openssl("req", *ec, "-keyout", str(key), "-out", str(csr), "-subj", f"/CN={name}")
        _openssl(
            "x509", "-req", "-in", str(csr), "-CA", str(ca), "-CAkey", str(ca_key),
            "-CAcreateserial", "-out", str(crt), "-days", str(days), "-extfile", str(ext),
        )  # fmt: skip
        os.chmod(key, 0o600)
        csr.unlink()
        ext.unlink()
        out.append(crt)
    return out


def _san(host: str) -> str:
    if host.startswith(("DNS:", "IP:")):
        return host
    is_ip = host.replace(".", "").isdigit() or ":" in host
    return f"IP:{host}" if is_ip else f"DNS:{host}"


def acl_config(
    users: list[str],
    operators: list[str] = (OPERATOR,),
    local_services: list[str] = SERVICES,
    link_peers: list[str] = (),
) -> dict:
    """Zenoh `access_control` for a router whose clients are `users` (service names are
    their roles; `operators` hold the operator role). `link_peers` name the routers linked
    to this one, matched by username and by TLS certificate common name: they may carry
    every key except a privileged one all of whose roles are among `local_services` (its
    producers live on this host, so it never legitimately arrives over the link).
    Default deny: an identity in neither list can do nothing."""
    peers = [p for p in link_peers if p]
    clients = [u for u in users if u not in peers]
    if not clients and not peers:
        raise ValueError("access control needs at least one user or linked router")
    rules: list[dict] = [
        {
            "id": "robot-keys",
            "messages": _ALL_MESSAGES,
            "flows": ["ingress", "egress"],
            "permission": "allow",
            "key_exprs": [f"{keys.ROOT}/**"],
        }
    ]
    subjects: list[dict] = []
    policies: list[dict] = []

    def subject(sid: str, **match: list[str]) -> str:
        subjects.append({"id": sid, **match})
        return sid

    everyone = []
    if clients:
        everyone.append(subject("clients", usernames=clients))
    if peers:
        everyone += [
            subject("peers-by-name", usernames=peers),
            subject("peers-by-cert", cert_common_names=peers),
        ]
    policies.append({"id": "base", "rules": ["robot-keys"], "subjects": everyone})
    for suffix, roles in PRIVILEGED.items():
        holders = {OPERATOR: list(operators)}
        allowed = {u for r in roles for u in holders.get(r, [r])}
        denied = [u for u in clients if u not in allowed]
        refuse = []
        if denied:
            refuse.append(subject(f"not-{suffix}", usernames=denied))
        if peers and set(roles) <= set(local_services):
            refuse += ["peers-by-name", "peers-by-cert"]
        if not refuse:
            continue
        rid = f"only-{'-'.join(roles)}:{suffix}"
        rules.append(
            {
                "id": rid,
                "messages": ["put", "delete"],
                "flows": ["ingress"],
                "permission": "deny",
                "key_exprs": [f"{keys.ROOT}/*/{suffix}"],
            }
        )
        policies.append({"id": f"refuse:{suffix}", "rules": [rid], "subjects": refuse})
    return {
        "enabled": True,
        "default_permission": "deny",
        "rules": rules,
        "subjects": subjects,
        "policies": policies,
    }
