"""Versioned data documents (scenes, arrangements, datasets): a format name and version on top of a model; and
the digest of the source files a cached or trained result depends on."""

from __future__ import annotations

import hashlib
from collections.abc import Callable, Iterable, Mapping
from pathlib import Path
from typing import Any, TypeVar

from pydantic import BaseModel, ValidationError

M = TypeVar("M", bound=BaseModel)


def _loc_str(loc: tuple[int | str, ...]) -> str:
    out = ""
    for part in loc:
        out += f"[{part}]" if isinstance(part, int) else (f".{part}" if out else str(part))
    return out


def format_validation_error(err: ValidationError, what: str) -> str:
    """Render a pydantic error as lines `<what>: <field path>: <message>`."""
    lines = []
    for e in err.errors():
        msg = e["msg"].removeprefix("Value error, ")
        loc = _loc_str(tuple(e["loc"]))
        for part in msg.split("\n"):
            lines.append(f"{what}: {loc}: {part}" if loc else f"{what}: {part}")
    return "\n".join(lines)


def parse_versioned(
    d: Any, model: type[M], fmt: str, version: int, what: str, error: type[Exception], *, header_required: bool = True
) -> M:
    """Validate a document's format/version header and body; raise `error` naming the bad field."""
    if not isinstance(d, Mapping):
        raise error(f"{what}: top level must be a mapping (got {type(d).__name__})")
    body = dict(d)
    default_fmt, default_version = (None, None) if header_required else (fmt, version)
    got_fmt, got_version = body.pop("format", default_fmt), body.pop("version", default_version)
    if got_fmt != fmt:
        raise error(f"{what}: format: must be {fmt!r} (got {got_fmt!r})")
    if got_version != version:
        raise error(f"{what}: version: must be {version} (got {got_version!r})")
    try:
        return model.model_validate(body)
    except ValidationError as e:
        raise error(format_validation_error(e, what)) from None


def dump_versioned(obj: BaseModel, fmt: str, version: int) -> dict[str, Any]:
    """The plain (JSON/YAML-able) dictionary of a model with its format and version."""
    return {"format": fmt, "version": version, **obj.model_dump(mode="json")}


def source_digest(root: Path, paths: Iterable[str], length: int = 16) -> str:
    """A short hash of files' names (relative to `root`) and contents: what a cached or trained result depends on."""
    h = hashlib.sha256()
    for rel in sorted(paths):
        h.update(rel.encode() + b"\0")
        h.update((root / rel).read_bytes())
    return h.hexdigest()[:length]


def read_document(path: str | Path, what: str, error: type[Exception], loads: Callable[[str], Any],
                  malformed: type[Exception], language: str) -> Any:
    """The decoded text of a file, or `error` saying why it cannot be read or decoded (`what` names the file)."""
    try:
        text = Path(path).read_text()
    except OSError as e:
        raise error(f"{what} {path}: cannot read: {e.strerror or e}") from None
    try:
        return loads(text)
    except malformed as e:
        raise error(f"{what} {path}: invalid {language}: {e}") from None
