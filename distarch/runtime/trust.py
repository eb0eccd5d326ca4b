"""Who a deployment trusts: each party's signing keys, and the operators, from its file.

With ``signing`` on (by default whenever ``zenoh.security`` is set), every host
signs its messages with its private key and checks every message it receives
against the public key of the party the message's key names
(:mod:`distarch.runtime.signing`). The keys come from the deployment file's
templates, ``{host}`` replaced by each party's name:

=====================  ========================================  ======================
                       ``signing.private_key`` / ``public_key``  default (TLS on)
=====================  ========================================  ======================
a host's own key       ``keys/{host}.key``                       ``security.private_key``
everyone's public key  ``keys/{host}.pub`` (or a certificate)    ``security.certificate``
=====================  ========================================  ======================

Operators (people's ``distarch goal`` sessions) are listed by name
(``signing.operators`` and ``zenoh.security.operators``); their public keys come
from the same template. With a root CA (TLS on), every certificate must be issued
by it and name its party.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

from distarch.errors import ConfigError

from . import signing

if TYPE_CHECKING:
    from .deployment import Plan

__all__ = ["Trust", "host_trust", "operator_signer", "trust_of"]


@dataclass(frozen=True)
class Trust:
    """The resolved signing settings of a deployment (absolute paths)."""

    private_key: str
    """The template of each party's private key (``{host}`` not yet replaced)."""
    public_key: str
    """The template of each party's public key or certificate."""
    root_ca: Path | None
    operators: tuple[str, ...]
    base: Path

    def path(self, template: str, name: str) -> Path:
        p = Path(template.replace("{host}", name)).expanduser()
        return p if p.is_absolute() else (self.base / p).resolve()

    def signer(self, name: str, private_key: str | Path | None = None) -> signing.Signer:
        """The signer of party ``name`` (its key from the template, or ``private_key``)."""
        path = Path(private_key) if private_key is not None else self.path(self.private_key, name)
        return signing.Signer(signing.load_private_key(path))

    def verifier(self, parties: tuple[str, ...]) -> signing.Verifier:
        """A verifier that knows every one of ``parties`` and the operators."""
        keys = {
            p: signing.load_public_key(self.path(self.public_key, p), p, self.root_ca)
            for p in dict.fromkeys((*parties, *self.operators))
        }
        return signing.Verifier(keys)


def trust_of(plan: Plan) -> Trust | None:
    """The signing settings of ``plan``; ``None`` when its messages are not signed."""
    spec = plan.spec
    sec = spec.zenoh.security
    sig = spec.signing
    if sig is None and sec is None:
        return None
    if sig is not None and not sig.enabled:
        return None
    private = sig.private_key if sig is not None else None
    public = sig.public_key if sig is not None else None
    if private is None:
        if sec is None:
            raise ConfigError("signing: give private_key (or turn zenoh.security on)")
        private = sec.private_key
    if public is None:
        if sec is None:
            raise ConfigError("signing: give public_key (or turn zenoh.security on)")
        public = sec.certificate
    named = [*(sig.operators if sig else []), *(sec.operators if sec else [])]
    operators = tuple(dict.fromkeys(named))
    root = plan.security_path(sec.root_ca, "") if sec is not None else None
    return Trust(private, public, root, operators, plan.base)


def operator_signer(plan: Plan, name: str, private_key: str | Path | None) -> signing.Signer | None:
    """The signer of operator ``name`` for ``plan`` (``None`` if nothing is signed)."""
    trust = trust_of(plan)
    if trust is None:
        return None
    if name not in trust.operators:
        raise ConfigError(
            f"operator {name!r} is not listed in the deployment's operators"
            f" ({', '.join(trust.operators) or 'none'}): the clock would refuse it"
        )
    return trust.signer(name, private_key)


def host_trust(
    plan: Plan, host: str
) -> tuple[signing.Signer | None, signing.Verifier | None, tuple[str, ...] | None]:
    """What host ``host`` of ``plan`` signs with, verifies with, and which operators it
    takes goal changes from (``None``: anyone who can reach it, security being off)."""
    trust = trust_of(plan)
    sec = plan.spec.zenoh.security
    if trust is None:
        return None, None, (tuple(sec.operators) if sec is not None else None)
    return trust.signer(host), trust.verifier(plan.host_names), trust.operators
