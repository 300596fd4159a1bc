"""The secure folder made by `iqa secure init`: where the CA, each role's certificate, key and password live.

    DIR/                      0700
      ca/ca.pem, ca.key       the certificate authority (its key signs new certificates; keep it on this machine)
      router/cert.pem, key.pem, users.txt
                              the router's TLS identity and the password of every role (Zenoh's dictionary_file)
      <role>/ca.pem, cert.pem, key.pem, password
                              one folder per role, self-contained: copy it to the machine that uses the role

Every file is 0600. Reading refuses a key or password that others may read, as ssh does.
"""

from __future__ import annotations

import stat
from dataclasses import dataclass
from pathlib import Path

from schemas.registry import Role

ROUTER = "router"
CA = "ca"


class CredentialsError(RuntimeError):
    """A secure folder is missing a file, or a secret in it is readable by others."""


def common_name(role: Role) -> str:
    """The certificate subject CN of a role (what the router's access control matches)."""
    return f"iqa-{role.value}"


def check_private(path: Path) -> Path:
    """The path, if it is a file that only its owner may read; else a clear error."""
    try:
        mode = path.stat().st_mode
    except OSError as exc:
        raise CredentialsError(f"missing {path} ({exc.strerror}); create the folder with `iqa secure init`") from None
    if not stat.S_ISREG(mode):
        raise CredentialsError(f"{path} is not a file")
    if mode & (stat.S_IRWXG | stat.S_IRWXO):
        raise CredentialsError(f"{path} is open to other users (mode {stat.S_IMODE(mode):04o}); run chmod 600 on it")
    return path


def require_file(path: Path) -> Path:
    """The path, if it is a file; else an error that says how to make it."""
    if not path.is_file():
        raise CredentialsError(f"missing {path}; create the folder with `iqa secure init`")
    return path


@dataclass(frozen=True)
class RoleFiles:
    """The files one role needs to join the bus."""

    folder: Path

    @property
    def ca_cert(self) -> Path:
        """The CA certificate that signed the router's certificate."""
        return self.folder / "ca.pem"

    @property
    def cert(self) -> Path:
        """This role's client certificate."""
        return self.folder / "cert.pem"

    @property
    def key(self) -> Path:
        """This role's private key."""
        return self.folder / "key.pem"

    @property
    def password_file(self) -> Path:
        """This role's password (one line)."""
        return self.folder / "password"

    def read_password(self) -> str:
        """The password, read from its 0600 file; never logged."""
        text = check_private(self.password_file).read_text().strip()
        if not text or ":" in text or "\n" in text:
            raise CredentialsError(f"{self.password_file} must hold one password on one line, without ':'")
        return text

    def checked(self) -> RoleFiles:
        """Self, after checking that every file is there and the secrets are private."""
        require_file(self.ca_cert)
        require_file(self.cert)
        check_private(self.key)
        check_private(self.password_file)
        return self


@dataclass(frozen=True)
class RouterFiles:
    """The files the router needs: its TLS identity, the CA of the clients and the password dictionary."""

    folder: Path

    @property
    def cert(self) -> Path:
        """The router's server certificate (its SANs name the hosts clients dial)."""
        return self.folder / "cert.pem"

    @property
    def key(self) -> Path:
        """The router's private key."""
        return self.folder / "key.pem"

    @property
    def users(self) -> Path:
        """Zenoh's dictionary_file: one `role:password` line per role."""
        return self.folder / "users.txt"

    def checked(self) -> RouterFiles:
        """Self, after checking that every file is there and the secrets are private."""
        require_file(self.cert)
        check_private(self.key)
        check_private(self.users)
        return self


@dataclass(frozen=True)
class SecureDir:
    """A secure folder and the paths inside it."""

    root: Path

    @property
    def ca_cert(self) -> Path:
        """The CA certificate."""
        return self.root / CA / "ca.pem"

    @property
    def ca_key(self) -> Path:
        """The CA's private key."""
        return self.root / CA / "ca.key"

    def role(self, role: Role) -> RoleFiles:
        """The folder of one role."""
        return RoleFiles(self.root / role.value)

    @property
    def router(self) -> RouterFiles:
        """The router's folder."""
        return RouterFiles(self.root / ROUTER)
