"""`iqa secure init` and `rotate`: what they write, with which modes, and that nothing secret is printed."""

from __future__ import annotations

import stat

import pytest
from cryptography import x509
from cryptography.x509.oid import ExtendedKeyUsageOID, NameOID
from typer.testing import CliRunner

from bus.credentials import SecureDir
from iqa.cli import app
from iqa.secure import SecureInitError, init, rotate
from schemas.registry import Role

runner = CliRunner()


def cert(path) -> x509.Certificate:
    return x509.load_pem_x509_certificate(path.read_bytes())


def passwords(folder: SecureDir) -> dict[Role, str]:
    return {role: folder.role(role).read_password() for role in Role}


def test_init_writes_private_files_and_prints_no_secret(tmp_path) -> None:
    root = tmp_path / "creds"
    out = runner.invoke(app, ["secure", "init", str(root), "--host", "10.0.0.5", "--host", "robot.local"])
    assert out.exit_code == 0, out.output
    folder = SecureDir(root)
    for path in root.rglob("*"):
        mode = stat.S_IMODE(path.stat().st_mode)
        assert mode == (0o700 if path.is_dir() else 0o600), path
        assert str(path) in out.output or path.is_dir()
    assert stat.S_IMODE(root.stat().st_mode) == 0o700
    for secret in passwords(folder).values():
        assert secret not in out.output
    assert "PRIVATE KEY" not in out.output
    users = folder.router.users.read_text().splitlines()
    assert users == [f"{role.value}:{pw}" for role, pw in passwords(folder).items()]


def test_certificates_name_the_roles_and_the_router_hosts(tmp_path) -> None:
    folder = SecureDir(tmp_path / "creds")
    init(folder.root, ["10.0.0.5", "robot.local"])
    router = cert(folder.router.cert)
    sans = router.extensions.get_extension_for_class(x509.SubjectAlternativeName).value
    assert {str(ip) for ip in sans.get_values_for_type(x509.IPAddress)} == {"127.0.0.1", "::1", "10.0.0.5"}
    assert set(sans.get_values_for_type(x509.DNSName)) == {"localhost", "robot.local"}
    ca = cert(folder.ca_cert)
    assert ca.extensions.get_extension_for_class(x509.BasicConstraints).value.ca
    for role in Role:
        leaf = cert(folder.role(role).cert)
        assert leaf.subject.get_attributes_for_oid(NameOID.COMMON_NAME)[0].value == f"iqa-{role.value}"
        assert leaf.issuer == ca.subject
        usage = leaf.extensions.get_extension_for_class(x509.ExtendedKeyUsage).value
        assert list(usage) == [ExtendedKeyUsageOID.CLIENT_AUTH]
        leaf.verify_directly_issued_by(ca)
        assert folder.role(role).ca_cert.read_bytes() == folder.ca_cert.read_bytes()


def test_init_does_not_overwrite_without_force(tmp_path) -> None:
    folder = SecureDir(tmp_path / "creds")
    init(folder.root, [])
    before = passwords(folder)
    out = runner.invoke(app, ["secure", "init", str(folder.root)])
    assert out.exit_code == 2 and "--force" in out.output
    assert passwords(folder) == before
    init(folder.root, [], force=True)
    after = passwords(folder)
    assert all(after[r] != before[r] for r in Role)


def test_rotating_one_role_keeps_the_others_and_the_ca(tmp_path) -> None:
    folder = SecureDir(tmp_path / "creds")
    init(folder.root, ["10.0.0.5"])
    before, ca, router = passwords(folder), folder.ca_cert.read_bytes(), folder.router.cert.read_bytes()
    old_viewer = folder.role(Role.VIEWER).cert.read_bytes()
    rotate(folder.root, ["viewer"])
    after = passwords(folder)
    assert after[Role.VIEWER] != before[Role.VIEWER]
    assert {r: after[r] for r in Role if r is not Role.VIEWER} == {r: before[r] for r in Role if r is not Role.VIEWER}
    assert folder.role(Role.VIEWER).cert.read_bytes() != old_viewer
    assert folder.ca_cert.read_bytes() == ca and folder.router.cert.read_bytes() == router
    assert f"viewer:{after[Role.VIEWER]}" in folder.router.users.read_text()
    rotate(folder.root, ["router"])  # keeps the hosts it named
    sans = cert(folder.router.cert).extensions.get_extension_for_class(x509.SubjectAlternativeName).value
    assert "10.0.0.5" in {str(ip) for ip in sans.get_values_for_type(x509.IPAddress)}


@pytest.mark.parametrize("host", ["bad host", "-x", "a..b"])
def test_a_bad_host_is_refused_before_anything_is_written(tmp_path, host: str) -> None:
    with pytest.raises(SecureInitError, match="neither an IP address nor a host name"):
        init(tmp_path / "creds", [host])
    assert not (tmp_path / "creds").exists()


def test_rotate_without_a_ca_or_with_an_unknown_role_is_refused(tmp_path) -> None:
    with pytest.raises(SecureInitError, match="iqa secure init"):
        rotate(tmp_path / "none", ["viewer"])
    init(tmp_path / "creds", [])
    with pytest.raises(SecureInitError, match="choose from"):
        rotate(tmp_path / "creds", ["admin"])
