#!/usr/bin/env python3
"""Make a test certificate authority and one certificate per host, for TLS with mTLS.

    python deploy/secured/make_certs.py --out deploy/secured/certs robot nav nav2 vision
    python deploy/secured/make_certs.py --out certs --san robot=robot.lan,10.0.0.5 robot nav

Writes into ``--out``:

* ``ca.pem`` / ``ca.key``: a self-signed root CA (keep ``ca.key`` off the robots);
* ``<host>.pem`` / ``<host>.key``: a certificate signed by the CA whose **common name
  is the host's name** (the access-control policy names hosts by it), usable both to
  listen and to connect (extended key usage serverAuth + clientAuth). Its subject
  alternative names are the host name, ``localhost`` and ``127.0.0.1`` plus any
  ``--san HOST=NAME,IP,...``: a client checks the listener's certificate against the
  name or address in its ``tls/NAME:PORT`` endpoint;
* with ``--usrpwd``: ``<host>.password`` (a random password per host) and
  ``users.txt`` (the ``user:password`` dictionary the listening hosts check);
* with ``--stranger NAME``: a second CA ``NAME-ca.pem`` and ``NAME.pem`` / ``NAME.key``
  signed by it (a party the deployment does not trust, for tests).

Keys are ECDSA P-256. Uses the ``cryptography`` package if it is installed, else the
``openssl`` command (``--backend`` chooses). Certificates are for tests and examples:
valid for ``--days`` (default 30), no revocation.
"""

from __future__ import annotations

import argparse
import datetime as dt
import ipaddress
import os
import secrets
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path


def _sans(host: str, extra: list[str]) -> list[str]:
    """Subject alternative names of ``host``'s certificate (DNS names and IPs)."""
    out: list[str] = []
    for n in [host, "localhost", "127.0.0.1", *extra]:
        if n and n not in out:
            out.append(n)
    return out


def _is_ip(name: str) -> bool:
    try:
        ipaddress.ip_address(name)
    except ValueError:
        return False
    return True


def _write_key(path: Path, data: bytes) -> None:
    path.write_bytes(data)
    os.chmod(path, 0o600)


# -- the cryptography backend ---------------------------------------------------------------


def _crypto_make(out: Path, ca_name: str, leaves: dict[str, list[str]], days: int) -> None:
    from cryptography import x509
    from cryptography.hazmat.primitives import hashes, serialization
    from cryptography.hazmat.primitives.asymmetric import ec
    from cryptography.x509.oid import ExtendedKeyUsageOID, NameOID

    now = dt.datetime.now(dt.UTC) - dt.timedelta(minutes=5)
    until = now + dt.timedelta(days=days)

    def key_pem(k: ec.EllipticCurvePrivateKey) -> bytes:
        return k.private_bytes(
            serialization.Encoding.PEM,
            serialization.PrivateFormat.PKCS8,
            serialization.NoEncryption(),
        )

    ca_key = ec.generate_private_key(ec.SECP256R1())
    ca_subject = x509.Name([x509.NameAttribute(NameOID.COMMON_NAME, ca_name)])
    ca = (
        x509.CertificateBuilder()
        .subject_name(ca_subject)
        .issuer_name(ca_subject)
        .public_key(ca_key.public_key())
        .serial_number(x509.random_serial_number())
        .not_valid_before(now)
        .not_valid_after(until)
        .add_extension(x509.BasicConstraints(ca=True, path_length=0), critical=True)
        .add_extension(
            x509.KeyUsage(
                digital_signature=True,
                content_commitment=False,
                key_encipherment=False,
                data_encipherment=False,
                key_agreement=False,
                key_cert_sign=True,
                crl_sign=True,
                encipher_only=False,
                decipher_only=False,
            ),
            critical=True,
        )
        .add_extension(x509.SubjectKeyIdentifier.from_public_key(ca_key.public_key()), False)
        .sign(ca_key, hashes.SHA256())
    )
    (out / f"{ca_name}.pem").write_bytes(ca.public_bytes(serialization.Encoding.PEM))
    _write_key(out / f"{ca_name}.key", key_pem(ca_key))
    for host, names in leaves.items():
        k = ec.generate_private_key(ec.SECP256R1())
        alt: list[x509.GeneralName] = [
            x509.IPAddress(ipaddress.ip_address(n)) if _is_ip(n) else x509.DNSName(n) for n in names
        ]
        cert = (
            x509.CertificateBuilder()
            .subject_name(x509.Name([x509.NameAttribute(NameOID.COMMON_NAME, host)]))
            .issuer_name(ca_subject)
            .public_key(k.public_key())
            .serial_number(x509.random_serial_number())
            .not_valid_before(now)
            .not_valid_after(until)
            .add_extension(x509.BasicConstraints(ca=False, path_length=None), critical=True)
            .add_extension(x509.SubjectAlternativeName(alt), critical=False)
            .add_extension(
                x509.ExtendedKeyUsage(
                    [ExtendedKeyUsageOID.SERVER_AUTH, ExtendedKeyUsageOID.CLIENT_AUTH]
                ),
                critical=False,
            )
            .add_extension(
                x509.AuthorityKeyIdentifier.from_issuer_public_key(ca_key.public_key()), False
            )
            .sign(ca_key, hashes.SHA256())
        )
        (out / f"{host}.pem").write_bytes(cert.public_bytes(serialization.Encoding.PEM))
        _write_key(out / f"{host}.key", key_pem(k))


# -- the openssl backend --------------------------------------------------------------------


def _openssl_make(out: Path, ca_name: str, leaves: dict[str, list[str]], days: int) -> None:
    def run(*args: str) -> None:
        subprocess.run(["openssl", *args], check=True, capture_output=True)

    ca_pem, ca_key = out / f"{ca_name}.pem", out / f"{ca_name}.key"
    run("ecparam", "-name", "prime256v1", "-genkey", "-noout", "-out", str(ca_key))
    run(
        "req",
        "-x509",
        "-new",
        "-key",
        str(ca_key),
        "-sha256",
        "-days",
        str(days),
        "-subj",
        f"/CN={ca_name}",
        "-out",
        str(ca_pem),
        "-addext",
        "basicConstraints=critical,CA:TRUE,pathlen:0",
        "-addext",
        "keyUsage=critical,keyCertSign,cRLSign,digitalSignature",
    )
    os.chmod(ca_key, 0o600)
    with tempfile.TemporaryDirectory() as tmp:
        for host, names in leaves.items():
            key, pem = out / f"{host}.key", out / f"{host}.pem"
            csr, ext = Path(tmp) / f"{host}.csr", Path(tmp) / f"{host}.ext"
            alt = ",".join(f"IP:{n}" if _is_ip(n) else f"DNS:{n}" for n in names)
            ext.write_text(
                "basicConstraints=critical,CA:FALSE\n"
                f"subjectAltName={alt}\n"
                "extendedKeyUsage=serverAuth,clientAuth\n"
            )
            run("ecparam", "-name", "prime256v1", "-genkey", "-noout", "-out", str(key))
            run("req", "-new", "-key", str(key), "-subj", f"/CN={host}", "-out", str(csr))
            run(
                "x509",
                "-req",
                "-in",
                str(csr),
                "-CA",
                str(ca_pem),
                "-CAkey",
                str(ca_key),
                "-CAcreateserial",
                "-CAserial",
                str(Path(tmp) / "ca.srl"),
                "-days",
                str(days),
                "-sha256",
                "-extfile",
                str(ext),
                "-out",
                str(pem),
            )
            os.chmod(key, 0o600)


def _backend(name: str) -> str:
    if name != "auto":
        return name
    try:
        import cryptography  # noqa: F401
    except ImportError:
        if shutil.which("openssl") is None:
            sys.exit("make_certs: neither the cryptography package nor openssl is available")
        return "openssl"
    return "cryptography"


def make(
    out: Path,
    hosts: list[str],
    *,
    sans: dict[str, list[str]] | None = None,
    strangers: list[str] | None = None,
    usrpwd: bool = False,
    days: int = 30,
    backend: str = "auto",
) -> str:
    """Write the CA, the hosts' and the strangers' files into ``out``; the backend used."""
    out.mkdir(parents=True, exist_ok=True)
    used = _backend(backend)
    make_one = _crypto_make if used == "cryptography" else _openssl_make
    sans = sans or {}
    make_one(out, "ca", {h: _sans(h, sans.get(h, [])) for h in hosts}, days)
    for s in strangers or []:
        make_one(out, f"{s}-ca", {s: _sans(s, [])}, days)
    if usrpwd:
        lines = []
        for h in hosts:
            pw = secrets.token_urlsafe(18)
            _write_key(out / f"{h}.password", pw.encode())
            lines.append(f"{h}:{pw}\n")
        _write_key(out / "users.txt", "".join(lines).encode())
    return used


def main(argv: list[str] | None = None) -> int:
    """Command line: ``make_certs.py --out DIR HOST...``."""
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("hosts", nargs="+", help="host names (each becomes a certificate's CN)")
    p.add_argument("--out", required=True, type=Path, help="directory to write into")
    p.add_argument(
        "--san",
        action="append",
        default=[],
        metavar="HOST=NAME,...",
        help="more DNS names / IP addresses for HOST's certificate",
    )
    p.add_argument("--stranger", action="append", default=[], help="a host under its own CA")
    p.add_argument("--usrpwd", action="store_true", help="also make passwords and users.txt")
    p.add_argument("--days", type=int, default=30)
    p.add_argument("--backend", choices=["auto", "cryptography", "openssl"], default="auto")
    a = p.parse_args(argv)
    sans: dict[str, list[str]] = {}
    for s in a.san:
        host, _, names = s.partition("=")
        sans.setdefault(host, []).extend(n for n in names.split(",") if n)
    used = make(
        a.out,
        a.hosts,
        sans=sans,
        strangers=a.stranger,
        usrpwd=a.usrpwd,
        days=a.days,
        backend=a.backend,
    )
    print(f"wrote a CA and {len(a.hosts)} host certificates to {a.out} (with {used})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
