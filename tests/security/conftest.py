"""Fixtures of the security tests: test certificates made once per session."""

from __future__ import annotations

import importlib.util
from pathlib import Path
from types import ModuleType

import pytest

ROOT = Path(__file__).resolve().parents[2]
MAKE_CERTS = ROOT / "deploy" / "secured" / "make_certs.py"

HOSTS = ("robot", "arm", "nav", "nav2", "vision", "intruder", "ops", "viewer")
"""Certificates signed by the deployment's CA (``intruder`` is signed but no member)."""
STRANGER = "evil"
"""A certificate under a CA of its own."""


def make_certs_module() -> ModuleType:
    """``deploy/secured/make_certs.py`` as a module."""
    spec = importlib.util.spec_from_file_location("make_certs", MAKE_CERTS)
    assert spec is not None and spec.loader is not None
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


@pytest.fixture(scope="session")
def certs(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A directory with ``ca.pem``, ``<host>.pem/.key/.password``, ``users.txt`` and the
    stranger's ``evil-ca.pem``, ``evil.pem/.key``."""
    out = tmp_path_factory.mktemp("certs")
    make_certs_module().make(out, list(HOSTS), strangers=[STRANGER], usrpwd=True)
    return out
