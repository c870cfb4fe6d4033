"""Who may speak on the bus, and in whose name: credentials per node, from one secret.

Every bus is secured. The graph's secret is a token of at least 32 characters in a
file that group and others cannot read (like an ssh key): the launch file's
``secret_file`` for a bus other machines reach, else one the launcher writes for the
run into its private runtime folder. From the token and a sender's **name** (each node
of the launch file, the launcher, and the tools that find the graph:
:data:`TOOL_NAMES`; a node started by hand, not in the launch file, joins as
:data:`GUEST`) are derived that sender's credentials (:class:`Credentials`), by
SHA-256 of a label, the name and the token:

* on a **tcp** bus, a CURVE key pair (and the proxy's own pair): the connection is
  authenticated by the key and encrypted, as a network needs;
* on an **ipc** bus, a ZMQ PLAIN password: the socket file lives in a folder only its
  user can enter, so there is nothing to eavesdrop on and no need to encrypt every
  frame (CURVE would, twice on its way: docs/runtime.md has what it costs); the
  password proves the name.

The launcher hands each node its own credentials only (in the node's environment),
never the token. The proxy's ZAP handler (:class:`ZapHandler`) admits exactly the
credentials of the graph's names, and gives each connection its name as ZAP User-Id;
the proxy stamps every frame it forwards with it (:mod:`ctroad.runtime.proxy`). A
receiver takes a frame only when the sender the frame claims (``name/pid``) is the
name the proxy stamped (:func:`ctroad.runtime.bus.split`), so a node cannot speak as
another, and its sequence numbers are kept under that authenticated name. A peer
without credentials the proxy admits cannot connect at all (the handshake fails:
nothing is delivered either way).
"""
from __future__ import annotations

import hashlib
import hmac
import json
import os
import secrets
import stat
import threading
from dataclasses import dataclass

import zmq
import zmq.utils.z85

from ctroad import CtroadError

MIN_TOKEN_CHARS = 32
ZAP_DOMAIN = "ctroad"
ZAP_ENDPOINT = "inproc://zeromq.zap.01"   # where libzmq asks (RFC 27)
#: What a node that is not in the launch file (started by hand, finding the graph by
#: its graph file) speaks as: it is let in, and cannot speak as any named node.
GUEST = "guest"
#: Names the tools that join a graph speak under (ident ``name/pid``): the launcher,
#: ``ctroad topic|node ...`` (cli), ``ctroad bag play``, ``ctroad teleop``, guests.
TOOL_NAMES = ("launcher", "cli", "bag_play", "teleop", GUEST)
#: The run's own secret, in the launcher's runtime folder, when the launch file names none.
RUN_SECRET_FILE = "bus.key"


class SecretError(CtroadError):
    """The bus secret file is missing, unreadable, too short or too open."""


def read_token(path: str) -> bytes:
    """The token in `path`, after checking its permissions and length.

    Raises:
        SecretError: missing, unreadable, readable by group/others, or too short.
    """
    try:
        st = os.stat(path)
        with open(path, "rb") as f:
            token = f.read().strip()
    except OSError as exc:
        raise SecretError(f"bus secret file {path}: {exc.strerror or exc}") from None
    if st.st_mode & (stat.S_IRWXG | stat.S_IRWXO):
        raise SecretError(f"bus secret file {path} is readable by others (mode {stat.S_IMODE(st.st_mode):o}): "
                          f"chmod 600 it")
    if len(token) < MIN_TOKEN_CHARS:
        raise SecretError(f"bus secret file {path} holds {len(token)} characters: at least "
                          f"{MIN_TOKEN_CHARS} are needed (e.g. python -c 'import secrets; "
                          f"print(secrets.token_urlsafe(32))' > FILE)")
    return token


def write_run_secret(folder: str) -> str:
    """A fresh token in `folder`/bus.key (mode 600); returns the file's path."""
    path = os.path.join(folder, RUN_SECRET_FILE)
    fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o600)
    with os.fdopen(fd, "w") as f:
        f.write(secrets.token_urlsafe(32) + "\n")
    return path


def _need_curve() -> None:
    if not zmq.has("curve"):
        raise SecretError("this libzmq has no CURVE support: a tcp bus cannot be secured")


def _digest(label: bytes, token: bytes) -> bytes:
    return hashlib.sha256(label + b"\0" + token).digest()


def _pair(label: bytes, token: bytes) -> tuple[bytes, bytes]:
    secret = zmq.utils.z85.encode(_digest(label, token))
    return zmq.curve_public(secret), secret


def server_pair(token: bytes) -> tuple[bytes, bytes]:
    """The proxy's (public, secret) CURVE keys, z85."""
    return _pair(b"ctroad-bus-server", token)


def name_pair(token: bytes, name: str) -> tuple[bytes, bytes]:
    """The (public, secret) CURVE keys, z85, of the sender called `name`."""
    return _pair(b"ctroad-bus-node\0" + name.encode(), token)


def name_password(token: bytes, name: str) -> bytes:
    """The PLAIN password (hex) of the sender called `name`."""
    return _digest(b"ctroad-bus-password\0" + name.encode(), token).hex().encode()


def name_of(ident: str) -> str:
    """The name part of a sender identity ``name/pid`` (``a0/playback/41`` → ``a0/playback``)."""
    return ident.rpartition("/")[0] or ident


def is_ipc(endpoint: str) -> bool:
    return endpoint.startswith("ipc://")


@dataclass(frozen=True)
class Credentials:
    """One sender's credentials on a secured bus: its `name` (what the proxy stamps),
    its PLAIN password (ipc), its CURVE key pair and the proxy's public key (tcp; z85)."""

    name: str
    password: bytes
    public: bytes
    secret: bytes
    server_public: bytes

    @classmethod
    def derive(cls, token: bytes, name: str) -> "Credentials":
        public, secret = name_pair(token, name)
        return cls(name, name_password(token, name), public, secret, server_pair(token)[0])

    @classmethod
    def from_file(cls, path: str, name: str) -> "Credentials":
        """Raises SecretError: the file is unusable."""
        return cls.derive(read_token(path), name)

    def to_env(self) -> str:
        return json.dumps({"name": self.name, "password": self.password.decode(), "secret": self.secret.decode(),
                           "server": self.server_public.decode()})

    @classmethod
    def from_env(cls, text: str) -> "Credentials":
        """Raises SecretError on malformed text."""
        try:
            d = json.loads(text)
            secret = str(d["secret"]).encode()
            return cls(str(d["name"]), str(d["password"]).encode(), zmq.curve_public(secret), secret,
                       str(d["server"]).encode())
        except (ValueError, KeyError, TypeError, zmq.ZMQError) as exc:
            raise SecretError(f"malformed bus credentials: {exc}") from None

    def secure(self, sock: zmq.Socket, endpoint: str) -> None:
        """Make `sock` (before it connects to the proxy at `endpoint`) a client of it
        under these credentials: PLAIN on ipc, CURVE on tcp.

        Raises:
            SecretError: tcp, and libzmq has no CURVE.
        """
        if is_ipc(endpoint):
            sock.plain_username = self.name.encode()
            sock.plain_password = self.password
            return
        _need_curve()
        sock.curve_serverkey = self.server_public
        sock.curve_publickey = self.public
        sock.curve_secretkey = self.secret


def secure_server(sock: zmq.Socket, token: bytes, endpoint: str) -> None:
    """Make `sock` (before it binds `endpoint`) a server that asks ZAP about each
    client: PLAIN on ipc, CURVE on tcp.

    Raises:
        SecretError: tcp, and libzmq has no CURVE.
    """
    if is_ipc(endpoint):
        sock.plain_server = True
    else:
        _need_curve()
        sock.curve_server = True
        sock.curve_secretkey = server_pair(token)[1]
    sock.zap_domain = ZAP_DOMAIN.encode()


class ZapHandler:
    """The proxy's ZAP handler (RFC 27), a thread: admits a client presenting the
    credentials of one of `names` or of a tool (:data:`TOOL_NAMES`), a PLAIN password
    or a CURVE key derived from `token`, and gives its connection that name as
    User-Id; refuses every other. `refused` counts the refused handshakes."""

    def __init__(self, ctx: zmq.Context, token: bytes, names: list[str] | tuple[str, ...] = ()) -> None:
        admitted = (*TOOL_NAMES, *names)
        self.passwords = {n.encode(): name_password(token, n) for n in admitted}
        self.keys = {zmq.utils.z85.decode(name_pair(token, n)[0]): n.encode() for n in admitted}
        self.refused = 0
        self._sock = ctx.socket(zmq.REP)
        self._sock.setsockopt(zmq.LINGER, 0)
        self._sock.bind(ZAP_ENDPOINT)   # before any bind of a secured socket in this context
        self._thread = threading.Thread(target=self._serve, name="zap", daemon=True)

    def start(self) -> "ZapHandler":
        self._thread.start()
        return self

    def _serve(self) -> None:
        sock = self._sock
        while True:
            try:
                request = sock.recv_multipart()
            except zmq.ContextTerminated:
                return
            sock.send_multipart(self.answer(request))

    def answer(self, request: list[bytes]) -> list[bytes]:
        """The reply frames to one ZAP request's frames."""
        version, request_id = (request + [b"", b""])[:2]
        if len(request) < 6 or version != b"1.0":
            return [b"1.0", request_id, b"400", b"malformed ZAP request", b"", b""]
        domain, mechanism, credentials = request[2], request[5], request[6:]
        name = None
        if mechanism == b"PLAIN" and len(credentials) == 2:
            expected = self.passwords.get(credentials[0])
            if expected is not None and hmac.compare_digest(expected, credentials[1]):
                name = credentials[0]
        elif mechanism == b"CURVE" and len(credentials) == 1:
            name = self.keys.get(credentials[0])
        if domain != ZAP_DOMAIN.encode() or name is None:
            self.refused += 1
            return [b"1.0", request_id, b"400", b"credentials not admitted", b"", b""]
        return [b"1.0", request_id, b"200", b"OK", name, b""]
