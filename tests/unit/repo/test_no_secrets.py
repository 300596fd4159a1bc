"""No private key or credential file is in the tree or anywhere in the git history."""

from __future__ import annotations

import re
import shutil
import subprocess
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[3]
# Spelled in two parts so that this file does not match itself.
PEM_PRIVATE = re.compile("-----BEGIN [A-Z ]*" + "PRIVATE KEY-----")
# What `iqa secure init` writes: a role's password file and the router's dictionary lines.
CREDENTIAL_NAMES = re.compile(r"(^|/)(password|users\.txt|ca\.key|key\.pem)$")
DICTIONARY_LINE = re.compile(r"^[+-]?(robot|operator|viewer):[A-Za-z0-9_-]{20,}$", re.MULTILINE)

pytestmark = pytest.mark.skipif(shutil.which("git") is None or not (ROOT / ".git").exists(),
                                reason="needs a git checkout")


def git(*args: str) -> str:
    return subprocess.run(["git", *args], cwd=ROOT, capture_output=True, text=True, check=True).stdout


def test_no_private_key_or_password_in_the_history() -> None:
    history = git("log", "--all", "-p", "--no-color", "--no-ext-diff")
    assert not PEM_PRIVATE.search(history)
    assert not DICTIONARY_LINE.search(history)
    names = git("log", "--all", "--name-only", "--pretty=format:").splitlines()
    assert [n for n in names if CREDENTIAL_NAMES.search(n)] == []


def test_no_private_key_in_the_tree() -> None:
    for name in git("ls-files", "-z").split("\0"):
        path = ROOT / name
        if name and path.is_file() and path.stat().st_size < 5_000_000:
            assert not PEM_PRIVATE.search(path.read_text(errors="ignore")), name
