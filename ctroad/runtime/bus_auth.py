"""A bus that other machines can reach needs a shared secret: CURVE, from one file.

A tcp bus on a non-loopback address is refused by the launch file check unless it
says ``allow_remote: true`` and names a ``secret_file``. Everyone in the graph (the
proxy, every node, the tools that find the graph) reads the same file: its content, a
token of at least 32 characters, is the shared secret. From it both key pairs are
derived (SHA-256 of a label and the token, as CURVE secret keys):

* the proxy's two bound sockets are CURVE servers with the server key pair, and its
  ZAP handler lets in only clients that present the client public key;
* every client socket (publishers, subscribers) uses the client key pair and the
  server public key.

So a peer without the file can neither connect (the handshake fails, nothing is
delivered either way) nor read the traffic (CURVE encrypts it). The file must not
be readable by group or others (like an ssh key): such a file is refused.
"""
from __future__ import annotations

import hashlib
import os
import stat
from dataclasses import dataclass

import zmq
import zmq.utils.z85

from ctroad import CtroadError

MIN_TOKEN_CHARS = 32
ZAP_DOMAIN = "ctroad"


class SecretError(CtroadError):
    """The bus secret file is missing, unreadable, too short or too open."""


@dataclass(frozen=True)
class CurveKeys:
    server_public: bytes
    server_secret: bytes
    client_public: bytes
    client_secret: bytes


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


def _pair(label: bytes, token: bytes) -> tuple[bytes, bytes]:
    secret = zmq.utils.z85.encode(hashlib.sha256(label + b"\0" + token).digest())
    return zmq.curve_public(secret), secret


def curve_keys(path: str) -> CurveKeys:
    """Both key pairs of the graph whose secret is in `path` (see the module doc)."""
    if not zmq.has("curve"):
        raise SecretError("this libzmq has no CURVE support: a secured bus cannot be used")
    token = read_token(path)
    sp, ss = _pair(b"ctroad-bus-server", token)
    cp, cs = _pair(b"ctroad-bus-client", token)
    return CurveKeys(sp, ss, cp, cs)


def secure_client(sock: zmq.Socket, keys: CurveKeys) -> None:
    """Make `sock` (before it connects) a CURVE client of the proxy."""
    sock.curve_serverkey = keys.server_public
    sock.curve_publickey = keys.client_public
    sock.curve_secretkey = keys.client_secret


def secure_server(sock: zmq.Socket, keys: CurveKeys) -> None:
    """Make `sock` (before it binds) a CURVE server that asks ZAP about each client."""
    sock.curve_server = True
    sock.curve_secretkey = keys.server_secret
    sock.zap_domain = ZAP_DOMAIN.encode()


class _OnlyOurClients:
    def __init__(self, client_public: bytes) -> None:
        self.client_public = client_public

    def callback(self, domain: str, key: bytes) -> bool:
        return key == self.client_public


def start_authenticator(ctx: zmq.Context, keys: CurveKeys):
    """A ZAP handler (a thread) that admits only the graph's client key; returns it."""
    from zmq.auth.thread import ThreadAuthenticator
    auth = ThreadAuthenticator(ctx)
    auth.start()
    auth.configure_curve_callback(domain=ZAP_DOMAIN, credentials_provider=_OnlyOurClients(keys.client_public))
    return auth
