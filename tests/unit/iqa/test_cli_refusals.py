"""The `iqa` command refuses clearly: an open listener, missing credentials, a remote role without them, no router."""

from __future__ import annotations

import socket

import pytest
from typer.testing import CliRunner

from iqa.cli import app
from support.endpoints import free_endpoint

runner = CliRunner()


def test_up_on_an_open_address_is_refused_and_starts_nothing(tmp_path) -> None:
    port = int(free_endpoint().rsplit(":", 1)[1])
    run_dir = tmp_path / "stack"
    out = runner.invoke(app, ["up", "--endpoint", f"tcp/0.0.0.0:{port}", "--run-dir", str(run_dir)])
    assert out.exit_code == 2
    assert "iqa secure init" in out.output and "--insecure" in out.output
    assert not run_dir.exists()  # no supervisor, no router
    with socket.socket() as s:
        assert s.connect_ex(("127.0.0.1", port)) != 0


def test_up_secure_with_missing_credentials_says_which(tmp_path) -> None:
    out = runner.invoke(app, ["up", "--secure", str(tmp_path / "none"), "--endpoint", "tls/0.0.0.0:7999",
                              "--run-dir", str(tmp_path / "stack")])
    assert out.exit_code == 2 and "iqa secure init" in out.output
    assert not (tmp_path / "stack").exists()


def test_a_remote_role_needs_a_secure_folder() -> None:
    out = runner.invoke(app, ["maps", "watch", "--role", "viewer"])
    assert out.exit_code == 2 and "--secure" in out.output


@pytest.mark.parametrize("command", [
    ["topics"], ["echo", "scan_front"], ["ask", "Is there an apple in the room?"], ["maps", "watch"],
    ["status", "--remote"], ["record", "x.rrd", "--duration", "1"],
])
def test_without_a_router_every_client_command_says_so_in_one_line(command, tmp_path, monkeypatch) -> None:
    monkeypatch.setenv("IQA_BUS_CONNECT_TIMEOUT_S", "0.5")
    monkeypatch.chdir(tmp_path)
    out = runner.invoke(app, [*command, "--endpoint", free_endpoint()])
    assert out.exit_code == 1 and isinstance(out.exception, SystemExit), out.output
    assert out.output.startswith("error: cannot join the bus at tcp/127.0.0.1:") and "Traceback" not in out.output


def test_echo_of_a_topic_the_role_may_not_read_is_refused_before_connecting(tmp_path) -> None:
    from iqa.secure import init

    init(tmp_path / "creds", [])
    out = runner.invoke(app, ["echo", "sim/truth", "--connect", "tls/127.0.0.1:7999", "--secure",
                              str(tmp_path / "creds"), "--role", "viewer"])
    assert out.exit_code == 2 and out.output.startswith("error: the viewer role may not read sim/truth")
    assert "Traceback" not in out.output
