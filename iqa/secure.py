"""Make the secure folder: a CA, the router's certificate, and a certificate, key and password per role.

Keys are P-256 (what rustls, under Zenoh's TLS links, accepts), written as unencrypted PKCS#8 in 0600 files
inside 0700 folders; nothing secret is printed. The layout is `bus.credentials`'s.
"""

from __future__ import annotations

import datetime as dt
import ipaddress
import os
import re
import secrets
from dataclasses import dataclass
from pathlib import Path

from cryptography import x509
from cryptography.hazmat.primitives import hashes, serialization
from cryptography.hazmat.primitives.asymmetric import ec
from cryptography.x509.oid import ExtendedKeyUsageOID, NameOID

from bus.credentials import CredentialsError, SecureDir, common_name
from schemas.registry import Role

LOCAL_HOSTS = ("localhost", "127.0.0.1", "::1")
ROUTER_CN = "iqa-router"
_LABEL = r"[A-Za-z0-9]([A-Za-z0-9-]{0,61}[A-Za-z0-9])?"
_HOSTNAME_RE = re.compile(rf"^(?=.{{1,253}}$){_LABEL}(\.{_LABEL})*$")


Authority = tuple[ec.EllipticCurvePrivateKey, x509.Certificate]  # the CA's key and certificate


class SecureInitError(RuntimeError):
    """The secure folder could not be made as asked (it exists, a host is invalid, the CA is missing)."""


@dataclass(frozen=True)
class Made:
    """One file written, and what it is."""

    path: Path
    what: str

    def line(self) -> str:
        """`0600 path  what`."""
        return f"{self.path.stat().st_mode & 0o777:04o} {self.path}  {self.what}"


def _name(cn: str) -> x509.Name:
    return x509.Name([x509.NameAttribute(NameOID.ORGANIZATION_NAME, "memorial-iqa"),
                      x509.NameAttribute(NameOID.COMMON_NAME, cn)])


def _key() -> ec.EllipticCurvePrivateKey:
    return ec.generate_private_key(ec.SECP256R1())


def _pem_key(key: ec.EllipticCurvePrivateKey) -> bytes:
    return key.private_bytes(serialization.Encoding.PEM, serialization.PrivateFormat.PKCS8,
                             serialization.NoEncryption())


def _pem_cert(cert: x509.Certificate) -> bytes:
    return cert.public_bytes(serialization.Encoding.PEM)


def san(host: str) -> x509.GeneralName:
    """A subject alternative name for an IP address or a DNS name; a clear error for anything else."""
    try:
        return x509.IPAddress(ipaddress.ip_address(host.strip("[]")))
    except ValueError:
        pass
    if not _HOSTNAME_RE.match(host):
        raise SecureInitError(f"--host {host!r} is neither an IP address nor a host name")
    return x509.DNSName(host)


def make_ca(days: int) -> Authority:
    """A self-signed CA that may sign leaf certificates only."""
    key = _key()
    now = dt.datetime.now(dt.UTC)
    ski = x509.SubjectKeyIdentifier.from_public_key(key.public_key())
    cert = (x509.CertificateBuilder().subject_name(_name("memorial-iqa CA")).issuer_name(_name("memorial-iqa CA"))
            .public_key(key.public_key()).serial_number(x509.random_serial_number())
            .not_valid_before(now - dt.timedelta(minutes=5)).not_valid_after(now + dt.timedelta(days=days))
            .add_extension(x509.BasicConstraints(ca=True, path_length=0), critical=True)
            .add_extension(x509.KeyUsage(digital_signature=False, content_commitment=False, key_encipherment=False,
                                         data_encipherment=False, key_agreement=False, key_cert_sign=True,
                                         crl_sign=True, encipher_only=False, decipher_only=False), critical=True)
            .add_extension(ski, critical=False)
            .sign(key, hashes.SHA256()))
    return key, cert


def issue(ca_key: ec.EllipticCurvePrivateKey, ca_cert: x509.Certificate, cn: str, days: int,
          hosts: list[str] | None = None) -> tuple[ec.EllipticCurvePrivateKey, x509.Certificate]:
    """A leaf certificate signed by the CA: a server's (with `hosts` as SANs) or a client's."""
    key = _key()
    now = dt.datetime.now(dt.UTC)
    usage = ExtendedKeyUsageOID.SERVER_AUTH if hosts is not None else ExtendedKeyUsageOID.CLIENT_AUTH
    builder = (x509.CertificateBuilder().subject_name(_name(cn)).issuer_name(ca_cert.subject)
               .public_key(key.public_key()).serial_number(x509.random_serial_number())
               .not_valid_before(now - dt.timedelta(minutes=5)).not_valid_after(now + dt.timedelta(days=days))
               .add_extension(x509.BasicConstraints(ca=False, path_length=None), critical=True)
               .add_extension(x509.KeyUsage(digital_signature=True, content_commitment=False, key_encipherment=False,
                                            data_encipherment=False, key_agreement=False, key_cert_sign=False,
                                            crl_sign=False, encipher_only=False, decipher_only=False), critical=True)
               .add_extension(x509.ExtendedKeyUsage([usage]), critical=False)
               .add_extension(x509.AuthorityKeyIdentifier.from_issuer_public_key(ca_key.public_key()), critical=False))
    if hosts is not None:
        builder = builder.add_extension(x509.SubjectAlternativeName([san(h) for h in hosts]), critical=False)
    else:
        builder = builder.add_extension(x509.SubjectAlternativeName([x509.DNSName(cn)]), critical=False)
    return key, builder.sign(ca_key, hashes.SHA256())


def _private_dir(path: Path) -> None:
    path.mkdir(mode=0o700, parents=True, exist_ok=True)
    os.chmod(path, 0o700)


def _write(path: Path, data: bytes, what: str, made: list[Made]) -> None:
    """Write a 0600 file atomically (a temporary file in the same folder, then a rename)."""
    _private_dir(path.parent)
    tmp = path.with_name(f".{path.name}.tmp")
    fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o600)
    try:
        os.fchmod(fd, 0o600)
        os.write(fd, data)
        os.fsync(fd)
    finally:
        os.close(fd)
    os.replace(tmp, path)
    made.append(Made(path, what))


def _write_role(folder: SecureDir, role: Role, ca: Authority, days: int, made: list[Made]) -> None:
    files = folder.role(role)
    key, cert = issue(ca[0], ca[1], common_name(role), days)
    _write(files.ca_cert, _pem_cert(ca[1]), "CA certificate (verifies the router)", made)
    _write(files.cert, _pem_cert(cert), f"{role.value} certificate, CN {common_name(role)}", made)
    _write(files.key, _pem_key(key), f"{role.value} private key", made)
    _write(files.password_file, (secrets.token_urlsafe(24) + "\n").encode(), f"{role.value} password", made)


def _write_router(folder: SecureDir, hosts: list[str], ca: Authority, days: int, made: list[Made]) -> None:
    names = list(dict.fromkeys([*LOCAL_HOSTS, *hosts]))
    key, cert = issue(ca[0], ca[1], ROUTER_CN, days, names)
    _write(folder.router.cert, _pem_cert(cert), f"router certificate for {', '.join(names)}", made)
    _write(folder.router.key, _pem_key(key), "router private key", made)


def _write_users(folder: SecureDir, made: list[Made]) -> None:
    lines = [f"{role.value}:{folder.role(role).read_password()}" for role in Role]
    _write(folder.router.users, ("\n".join(lines) + "\n").encode(), "every role's password (the router's)", made)


def init(root: Path, hosts: list[str], days: int = 365, force: bool = False) -> list[Made]:
    """Make a new CA and every certificate, key and password under `root`; refuse to replace without `force`."""
    folder = SecureDir(root)
    for host in hosts:
        san(host)
    if folder.ca_key.exists() and not force:
        raise SecureInitError(f"{root} already holds credentials; pass --force to replace all of them (every "
                              f"client then needs its new folder), or use `iqa secure rotate` for one role")
    _private_dir(root)
    made: list[Made] = []
    ca = make_ca(days=max(days, 3650))
    _write(folder.ca_key, _pem_key(ca[0]), "CA private key (signs new certificates; never copy it)", made)
    _write(folder.ca_cert, _pem_cert(ca[1]), "CA certificate", made)
    _write_router(folder, hosts, ca, days, made)
    for role in Role:
        _write_role(folder, role, ca, days, made)
    _write_users(folder, made)
    return made


def _load_ca(folder: SecureDir) -> Authority:
    if not folder.ca_key.exists():
        raise SecureInitError(f"no CA in {folder.root}; run `iqa secure init {folder.root}` first")
    try:
        key = serialization.load_pem_private_key(folder.ca_key.read_bytes(), password=None)
        cert = x509.load_pem_x509_certificate(folder.ca_cert.read_bytes())
    except (OSError, ValueError) as exc:
        raise SecureInitError(f"cannot read the CA in {folder.root / 'ca'}: {exc}") from None
    if not isinstance(key, ec.EllipticCurvePrivateKey):
        raise SecureInitError(f"{folder.ca_key} is not an EC key")
    return key, cert


def router_hosts(folder: SecureDir) -> list[str]:
    """The hosts the current router certificate names, beyond the local ones."""
    cert = x509.load_pem_x509_certificate(folder.router.cert.read_bytes())
    names = cert.extensions.get_extension_for_class(x509.SubjectAlternativeName).value
    found = [str(v) for v in names.get_values_for_type(x509.IPAddress)] + names.get_values_for_type(x509.DNSName)
    return [h for h in found if h not in LOCAL_HOSTS]


def rotate(root: Path, targets: list[str], hosts: list[str] | None = None, days: int = 365) -> list[Made]:
    """New keys, certificates and passwords for some roles (or the router's certificate), signed by the same CA."""
    folder = SecureDir(root)
    known = [r.value for r in Role] + ["router"]
    unknown = [t for t in targets if t not in known]
    if unknown or not targets:
        raise SecureInitError(f"rotate what? got {unknown or 'nothing'}; choose from {', '.join(known)}")
    ca = _load_ca(folder)
    made: list[Made] = []
    try:
        for target in dict.fromkeys(targets):
            if target == "router":
                _write_router(folder, hosts if hosts is not None else router_hosts(folder), ca, days, made)
            else:
                _write_role(folder, Role(target), ca, days, made)
        _write_users(folder, made)
    except CredentialsError as exc:
        raise SecureInitError(str(exc)) from None
    return made
