"""Signed messages: every host signs what it publishes, every receiver checks the sender.

Zenoh's access control filters hop by hop: a listening peer that relays for its
clients, or a router, could put words in another host's mouth. With signing on,
each message carries a signature by its sender's own private key, over the key
expression it is published on and its bytes, and a receiver accepts it only if
the public key of the host *named by the key* verifies it. So no relay, no peer
and no other member can forge a host's messages, whatever the network.

Wire form: ``payload = body || signature`` where ``body`` is the msgpack message
and ``signature`` is 64 bytes: Ed25519, or ECDSA P-256 with SHA-256 as the raw
``r || s`` pair (the test certificates of ``deploy/secured/make_certs.py`` carry
P-256 keys, so a host's TLS key can sign too). The signed bytes are
``deployment || 0x00 || body``; the body names its kind and its sender, and a
receiver takes it only from the key of that sender, verified with that sender's
public key. (Not the whole key expression: Zenoh 1.10 was seen to deliver a few
samples under another key of the same publisher after a link came back.)

What it does not do: keep a message secret (anyone on the network may read it),
or stop a sender from repeating its own old messages (the receiver's epoch and
cycle checks do that, see :mod:`distarch.runtime.protocol.inbox`).

Keys are PEM files: a private key per host; for every host (and operator) a
public key or a certificate. With a root CA given, a certificate must be issued
by it and its common name must be the party's name.

Measured (``python -m bench.signing``): see ``bench/README.md``.
"""

from __future__ import annotations

import datetime as _dt
from collections.abc import Mapping
from pathlib import Path
from typing import TYPE_CHECKING

from distarch.errors import ConfigError, DistarchError

if TYPE_CHECKING:
    from cryptography.hazmat.primitives.asymmetric.ec import (
        EllipticCurvePrivateKey,
        EllipticCurvePublicKey,
    )
    from cryptography.hazmat.primitives.asymmetric.ed25519 import (
        Ed25519PrivateKey,
        Ed25519PublicKey,
    )

    PrivateKey = Ed25519PrivateKey | EllipticCurvePrivateKey
    PublicKey = Ed25519PublicKey | EllipticCurvePublicKey

__all__ = [
    "SIGNATURE_BYTES",
    "SignatureError",
    "Signer",
    "Verifier",
    "generate_key",
    "load_private_key",
    "load_public_key",
]

SIGNATURE_BYTES = 64
"""Every signature's length on the wire."""


class SignatureError(DistarchError):
    """A message whose signature is missing or does not verify for its sender."""


def _signed(key: str, body: bytes) -> bytes:
    # key = distarch/<deployment>/<kind>/<host>: the deployment is signed, the kind and
    # the host travel in the body (and the key's host is the one verified).
    return key.split("/", 2)[1].encode() + b"\x00" + body


def _read(path: str | Path, what: str) -> bytes:
    p = Path(path)
    try:
        if not p.is_file():
            raise ConfigError(f"{what} {p}: not a file")
        if p.stat().st_size > 64 * 1024:
            raise ConfigError(f"{what} {p}: larger than 64 KiB, not a PEM key")
        return p.read_bytes()
    except OSError as e:
        raise ConfigError(f"{what} {p}: cannot read: {e.strerror}") from None


def load_private_key(path: str | Path) -> PrivateKey:
    """A PEM private key: Ed25519, or EC on P-256 (unencrypted)."""
    from cryptography.hazmat.primitives import serialization
    from cryptography.hazmat.primitives.asymmetric import ec, ed25519

    data = _read(path, "private key")
    try:
        key = serialization.load_pem_private_key(data, password=None)
    except (ValueError, TypeError) as e:
        raise ConfigError(f"private key {path}: not a PEM private key ({e})") from None
    if isinstance(key, ed25519.Ed25519PrivateKey):
        return key
    if isinstance(key, ec.EllipticCurvePrivateKey) and isinstance(key.curve, ec.SECP256R1):
        return key
    raise ConfigError(f"private key {path}: signing takes Ed25519 or EC P-256 keys")


def load_public_key(path: str | Path, name: str, root_ca: str | Path | None = None) -> PublicKey:
    """The public key of party ``name``: a PEM public key, or a certificate.

    A certificate's common name must be ``name``, and with ``root_ca`` it must be
    issued by that CA and valid now.
    """
    from cryptography import x509
    from cryptography.exceptions import InvalidSignature
    from cryptography.hazmat.primitives import serialization
    from cryptography.hazmat.primitives.asymmetric import ec, ed25519
    from cryptography.x509.oid import NameOID

    data = _read(path, f"public key of {name!r}")
    if b"BEGIN CERTIFICATE" in data:
        try:
            cert = x509.load_pem_x509_certificate(data)
        except ValueError as e:
            raise ConfigError(f"certificate {path}: not a PEM certificate ({e})") from None
        cns = [a.value for a in cert.subject.get_attributes_for_oid(NameOID.COMMON_NAME)]
        if cns != [name]:
            raise ConfigError(f"certificate {path}: common name {cns} is not [{name!r}]")
        if root_ca is not None:
            ca = x509.load_pem_x509_certificate(_read(root_ca, "root CA certificate"))
            try:
                cert.verify_directly_issued_by(ca)
            except (ValueError, TypeError, InvalidSignature) as e:
                raise ConfigError(
                    f"certificate {path}: not issued by the root CA {root_ca} ({e})"
                ) from None
            now = _dt.datetime.now(_dt.UTC)
            if not cert.not_valid_before_utc <= now <= cert.not_valid_after_utc:
                raise ConfigError(f"certificate {path}: not valid now (expired, or not yet)")
        key: object = cert.public_key()
    else:
        try:
            key = serialization.load_pem_public_key(data)
        except (ValueError, TypeError) as e:
            raise ConfigError(f"public key {path}: not a PEM public key ({e})") from None
    if isinstance(key, ed25519.Ed25519PublicKey):
        return key
    if isinstance(key, ec.EllipticCurvePublicKey) and isinstance(key.curve, ec.SECP256R1):
        return key
    raise ConfigError(f"public key {path}: signing takes Ed25519 or EC P-256 keys")


def generate_key(private: str | Path, public: str | Path) -> None:
    """Write a new Ed25519 key pair: ``private`` (PEM, mode 0600) and ``public`` (PEM)."""
    import os

    from cryptography.hazmat.primitives import serialization
    from cryptography.hazmat.primitives.asymmetric import ed25519

    key = ed25519.Ed25519PrivateKey.generate()
    pem = key.private_bytes(
        serialization.Encoding.PEM,
        serialization.PrivateFormat.PKCS8,
        serialization.NoEncryption(),
    )
    fd = os.open(private, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o600)
    with os.fdopen(fd, "wb") as f:
        f.write(pem)
    Path(public).write_bytes(
        key.public_key().public_bytes(
            serialization.Encoding.PEM, serialization.PublicFormat.SubjectPublicKeyInfo
        )
    )


class Signer:
    """Signs what one party publishes with its private key."""

    def __init__(self, key: PrivateKey) -> None:
        from cryptography.hazmat.primitives import hashes
        from cryptography.hazmat.primitives.asymmetric import ec, utils

        if isinstance(key, ec.EllipticCurvePrivateKey):
            algorithm = ec.ECDSA(hashes.SHA256())
            decode = utils.decode_dss_signature

            def sign(data: bytes) -> bytes:
                r, s = decode(key.sign(data, algorithm))
                return r.to_bytes(32, "big") + s.to_bytes(32, "big")

            self._sign = sign
        else:
            self._sign = key.sign

    def sign(self, key: str, body: bytes) -> bytes:
        """``body`` with its signature appended (what goes on ``key``)."""
        return body + self._sign(_signed(key, body))


class Verifier:
    """Checks that a payload was signed by the party its key names.

    ``keys``: every party's public key by name (hosts and operators).
    """

    def __init__(self, keys: Mapping[str, PublicKey]) -> None:
        from cryptography.exceptions import InvalidSignature
        from cryptography.hazmat.primitives import hashes
        from cryptography.hazmat.primitives.asymmetric import ec, utils

        self._invalid = InvalidSignature
        self._verify: dict[str, object] = {}
        algorithm = ec.ECDSA(hashes.SHA256())
        encode = utils.encode_dss_signature
        for name, pub in keys.items():
            if isinstance(pub, ec.EllipticCurvePublicKey):

                def verify(sig: bytes, data: bytes, pub: EllipticCurvePublicKey = pub) -> None:
                    r = int.from_bytes(sig[:32], "big")
                    s = int.from_bytes(sig[32:], "big")
                    pub.verify(encode(r, s), data, algorithm)

                self._verify[name] = verify
            else:
                self._verify[name] = pub.verify
        self.names = frozenset(keys)
        """The parties this verifier knows."""

    def open(self, sender: str, key: str, payload: bytes) -> bytes:
        """The message body of ``payload`` if ``sender`` signed it for ``key``;
        :class:`SignatureError` otherwise."""
        verify = self._verify.get(sender)
        if verify is None:
            raise SignatureError(f"no public key for {sender!r}")
        if len(payload) <= SIGNATURE_BYTES:
            raise SignatureError("too short to carry a signature")
        body, sig = payload[:-SIGNATURE_BYTES], payload[-SIGNATURE_BYTES:]
        try:
            verify(sig, _signed(key, body))  # type: ignore[operator]
        except self._invalid:
            raise SignatureError(f"bad signature for {sender!r}") from None
        return body
