"""Published bench results: the committed, machine-readable `docs/results/NAME.json` files that every number in
`docs/results.md` comes from (DESIGN §7), their schema, how a run's results.json becomes one, and the Markdown
headline tables the docs embed between markers.

A file is `{"format": FORMAT, "version": VERSION, "rows": [...], "run": {...}}` (a bare list of rows is read
too), one row per (suite, split, perception, configuration) of one run. Extra keys are allowed and kept.

The docs embed `iqa results table` of some files between two marker lines; the names are files in
`docs/results/`, space-separated:

    <!-- results:begin NAME.json [OTHER.json ...] -->
    (what `iqa results table docs/results/NAME.json [docs/results/OTHER.json ...]` prints)
    <!-- results:end -->
"""

from __future__ import annotations

import datetime
import json
import math
import re
import subprocess
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal

from pydantic import BaseModel, ConfigDict, Field, ValidationError

ROOT = Path(__file__).resolve().parents[2]
RESULTS_DIR = ROOT / "docs" / "results"
RESULTS_DOC = ROOT / "docs" / "results.md"
FORMAT = "memorial-iqa/bench-results"
VERSION = 1
PUBLISH_META = ("suite", "reproduce", "commit", "date_utc")  # what results.json's meta needs to be published
NAME = re.compile(r"[A-Za-z0-9][A-Za-z0-9._-]*")
BEGIN = re.compile(r"^<!-- results:begin (?P<names>[^>]*?) -->$")
END = "<!-- results:end -->"


class PublishError(ValueError):
    """A run that cannot be published, or a results file that is not one (the message says which and why)."""


class Accuracy(BaseModel):
    """Share of right answers per question type (None: the type had no episode) and overall."""

    model_config = ConfigDict(extra="allow")
    existence: float | None = Field(ge=0, le=1)
    counting: float | None = Field(ge=0, le=1)
    contains: float | None = Field(ge=0, le=1)
    overall: float = Field(ge=0, le=1)


class Row(BaseModel):
    """One configuration on one split of one suite, seen through one perception."""

    model_config = ConfigDict(extra="allow", populate_by_name=True)
    suite: str = Field(min_length=1, description="the `iqa bench --suite`")
    split: str = Field(min_length=1)
    perception: str = Field(min_length=1, description="oracle or learned")
    camera: str = Field(min_length=1, description='the simulated camera, e.g. "160x120 at 5 Hz"')
    decay_lambda: float = Field(alias="lambda", gt=0, le=1, description="eq. 3.2's λ (1: no memory)")
    early_stop: bool = Field(strict=True)
    memory_mode: str = Field(min_length=1)
    episodes: int = Field(strict=True, ge=1)
    accuracy: Accuracy
    mean_steps: float = Field(ge=0)
    early_stop_rate: float = Field(ge=0, le=1)
    command: str = Field(pattern=r"^iqa bench( |$)", description="the command line that reproduces the row")
    commit: str = Field(pattern=r"^[0-9a-f]{7,40}(-dirty)?$", description="git commit of the code that ran "
                        "(-dirty: tracked files had uncommitted changes)")
    date: datetime.date = Field(description="UTC date of the run")
    config: str | None = Field(None, description="the configuration's name in results.json")

    @property
    def label(self) -> str:
        """The configuration's name (as the bench names it), or one made from its fields."""
        return self.config or f"λ={self.decay_lambda:g} ES={'on' if self.early_stop else 'off'} {self.memory_mode}"


class PublishedResults(BaseModel):
    """One published results file."""

    model_config = ConfigDict(extra="allow")
    format: Literal["memorial-iqa/bench-results"]
    version: Literal[1]
    rows: list[Row] = Field(min_length=1)
    run: dict[str, Any] = Field(default_factory=dict, description="what else the run recorded (machine, time)")


def parse_results(text: str, where: str) -> PublishedResults:
    """A published results file's text as the model; PublishError naming the file and the first problem."""
    try:
        data = json.loads(text)
    except json.JSONDecodeError as exc:
        raise PublishError(f"{where}: not JSON ({exc})") from None
    if isinstance(data, list):  # a bare list of rows (DESIGN §7)
        data = {"format": FORMAT, "version": VERSION, "rows": data}
    try:
        return PublishedResults.model_validate(data)
    except ValidationError as exc:
        err = exc.errors()[0]
        loc = ".".join(str(p) for p in err["loc"]) or "the file"
        raise PublishError(f"{where}: not a published results file ({FORMAT} version {VERSION}): {loc}: "
                           f"{err['msg']}") from None


def load_results(path: Path) -> PublishedResults:
    """A published results file; PublishError if it is missing or malformed."""
    try:
        text = path.read_text()
    except OSError as exc:
        raise PublishError(f"{path}: unreadable ({exc.strerror or exc})") from None
    return parse_results(text, str(path))


def git_commit(root: Path = ROOT) -> str | None:
    """The commit checked out at `root`, with "-dirty" if tracked files have uncommitted changes (None: not a git
    checkout). Reads only: `status --no-optional-locks` does not touch the index."""
    def git(*args: str) -> str:
        return subprocess.run(["git", "--no-optional-locks", "-C", str(root), *args], capture_output=True,
                              text=True, check=True, timeout=60).stdout.strip()

    try:
        head = git("rev-parse", "HEAD")
        dirty = git("status", "--porcelain", "--untracked-files=no")
    except (OSError, subprocess.SubprocessError):
        return None
    return head + ("-dirty" if dirty else "")


def results_path(name: str, folder: Path = RESULTS_DIR) -> Path:
    """Where a published name goes (`NAME` or `NAME.json`); PublishError if it is not a plain file name."""
    stem = name.removesuffix(".json")
    if not NAME.fullmatch(stem):
        raise PublishError(f"a results name is letters, digits, '.', '_' or '-' (a file in {folder}), got {name!r}")
    return folder / f"{stem}.json"


def steps_by_position(episodes: Sequence[dict[str, Any]], config: str, split: str) -> dict[str, float]:
    """Mean steps of one configuration's episodes on one split by the task's position in its home's sequence
    (`breakdown.position_block`: before early stop may fire, up to task 15, then on)."""
    from iqa.evaluation.breakdown import position_block
    from services.planner.settings import PlannerCoreSettings

    first = PlannerCoreSettings().early_stop_min_tasks
    blocks: dict[str, list[int]] = {}
    for e in sorted((e for e in episodes if e.get("config") == config and e.get("split") == split),
                    key=lambda e: e["index"]):
        blocks.setdefault(position_block(int(e["index"]), first), []).append(int(e["steps"]))
    return {block: round(sum(steps) / len(steps), 2) for block, steps in blocks.items()}


def rows_of(results: dict[str, Any], where: str, episodes: Sequence[dict[str, Any]] = ()) -> PublishedResults:
    """A run's results.json (as read) as a published results file, with the mean steps by task position from
    its episodes (if given); PublishError saying what it lacks."""
    meta = results.get("meta") if isinstance(results, dict) else None
    configurations = results.get("configurations") if isinstance(results, dict) else None
    if not isinstance(meta, dict) or not isinstance(configurations, list):
        raise PublishError(f"{where}: not an iqa bench results.json (no meta and configurations)")
    missing = [k for k in PUBLISH_META if not meta.get(k)]
    if missing:
        raise PublishError(f"{where}: the run recorded no {', '.join(missing)} (a run from before publishing, or "
                           "outside a git checkout); run it again to publish it")
    if meta.get("failed_jobs"):
        raise PublishError(f"{where}: {len(meta['failed_jobs'])} jobs of the run failed; publish a complete run")
    if not configurations:
        raise PublishError(f"{where}: the run has no configuration")

    def share(value: Any) -> Any:
        return None if isinstance(value, float) and math.isnan(value) else value

    rows = []
    for c in configurations:
        if not isinstance(c, dict):
            raise PublishError(f"{where}: a configuration is not an object: {c!r}")
        try:
            by_type = c["accuracy_by_type"]
            rows.append({"suite": meta["suite"], "split": c["split"], "perception": c["perception"],
                         "camera": c["camera"], "lambda": c["decay_lambda"], "early_stop": c["early_stop"],
                         "memory_mode": c["memory_mode"], "episodes": c["episodes"],
                         "accuracy": {t: share(by_type.get(t)) for t in ("existence", "counting", "contains")}
                         | {"overall": share(c["accuracy"])},
                         "mean_steps": c["mean_steps"], "early_stop_rate": c["early_stop_rate"],
                         "command": meta["reproduce"], "commit": meta["commit"], "date": meta["date_utc"],
                         "config": c["config"], "median_steps": c.get("median_steps"),
                         "mean_path_length": c.get("mean_path_length"),
                         "early_stop_accuracy": share(c.get("early_stop_accuracy"))}
                        | ({"steps_by_position": steps_by_position(episodes, c["config"], c["split"])}
                           if episodes else {}))
        except (KeyError, TypeError, AttributeError) as exc:
            raise PublishError(f"{where}: configuration {c.get('config', '?')!r} lacks {exc}") from None
    run = {k: meta[k] for k in ("machine", "dataset_seed", "episodes", "seconds", "episodes_per_second")
           if k in meta}
    return parse_results(json.dumps({"format": FORMAT, "version": VERSION, "rows": rows, "run": run}), where)


def dump_results(published: PublishedResults) -> str:
    """A published results file's text (rows' λ as "lambda", dates as YYYY-MM-DD)."""
    return json.dumps(published.model_dump(mode="json", by_alias=True), indent=1, ensure_ascii=False) + "\n"


def publish(run: Path, name: str, folder: Path = RESULTS_DIR) -> Path:
    """Write a run folder's results.json as `folder/NAME.json` (replacing one of that name); PublishError if the
    run cannot be published."""
    source = run / "results.json"
    target = results_path(name, folder)
    try:
        results = json.loads(source.read_text())
    except OSError as exc:
        raise PublishError(f"{source}: unreadable ({exc.strerror or exc}); is {run} an iqa bench output folder?"
                           ) from None
    except json.JSONDecodeError as exc:
        raise PublishError(f"{source}: not JSON ({exc})") from None
    episodes_file = run / "episodes.json"
    try:
        episodes = json.loads(episodes_file.read_text()) if episodes_file.exists() else []
    except (OSError, json.JSONDecodeError) as exc:
        raise PublishError(f"{episodes_file}: unreadable ({exc})") from None
    text = dump_results(rows_of(results, str(source), episodes if isinstance(episodes, list) else []))
    folder.mkdir(parents=True, exist_ok=True)
    tmp = target.with_suffix(".tmp")
    tmp.write_text(text)
    tmp.replace(target)
    return target


def _share(value: float | None) -> str:
    return "–" if value is None else f"{value:.3f}"


def results_table(files: Sequence[tuple[str, PublishedResults]]) -> str:
    """Markdown headline tables of published files (name, contents): per suite and split, each perception's
    configurations with accuracy by question type, mean steps and early-stop rate; then each file's command,
    commit and date."""
    groups: dict[tuple[str, str], list[Row]] = {}
    for _, published in files:
        for row in published.rows:
            groups.setdefault((row.suite, row.split), []).append(row)
    lines = []
    for (suite, split), rows in groups.items():
        lines += [f"**{suite} suite, {split} split**", "",
                  "| perception | configuration | camera | episodes | existence | counting | contains | overall | "
                  "mean steps | early stop rate |", "|---|---|---|---|---|---|---|---|---|---|"]
        lines += [f"| {r.perception} | {r.label} | {r.camera} | {r.episodes} | {_share(r.accuracy.existence)} | "
                  f"{_share(r.accuracy.counting)} | {_share(r.accuracy.contains)} | {r.accuracy.overall:.3f} | "
                  f"{r.mean_steps:.1f} | {r.early_stop_rate:.2f} |" for r in rows]
        lines.append("")
    for name, published in files:
        for command, commit, day in dict.fromkeys((r.command, r.commit, r.date) for r in published.rows):
            short = commit[:12] + ("-dirty" if commit.endswith("-dirty") else "")
            lines.append(f"`{name}`: `{command}` (commit {short}, {day.isoformat()})")
    return "\n".join(lines) + "\n"


def table_of(paths: Iterable[Path]) -> str:
    """`iqa results table`: the headline tables of published files; PublishError on a malformed one."""
    return results_table([(p.name, load_results(p)) for p in paths])


@dataclass(frozen=True)
class Block:
    """A part of the docs between a begin and an end marker: the files it shows and what it says now."""

    names: tuple[str, ...]
    body: str
    line: int  # of the begin marker, from 1


def marked_blocks(text: str, where: str = "the docs") -> list[Block]:
    """The results blocks of a Markdown text; PublishError on an unclosed, nested, stray or empty marker."""
    blocks: list[Block] = []
    start: tuple[tuple[str, ...], int] | None = None
    body: list[str] = []
    for number, line in enumerate(text.splitlines(), 1):
        stripped = line.strip()
        begin = BEGIN.match(stripped)
        if begin or stripped.startswith("<!-- results:begin"):
            if start is not None:
                raise PublishError(f"{where}:{number}: a results block begins inside the one begun at line "
                                   f"{start[1]}")
            names = tuple(begin["names"].split()) if begin else ()
            if not names:
                raise PublishError(f"{where}:{number}: a results marker is <!-- results:begin NAME.json ... -->")
            start, body = (names, number), []
        elif stripped == END:
            if start is None:
                raise PublishError(f"{where}:{number}: {END} without a begin marker")
            blocks.append(Block(start[0], "\n".join(body), start[1]))
            start = None
        elif start is not None:
            body.append(line)
    if start is not None:
        raise PublishError(f"{where}:{start[1]}: the results block has no {END}")
    return blocks


def stale_blocks(text: str, folder: Path = RESULTS_DIR, where: str = "the docs") -> list[str]:
    """What is wrong with the docs' results blocks: each block that differs from `iqa results table` of its files
    now (or names a file that is missing or malformed), as a message."""
    problems = []
    for block in marked_blocks(text, where):
        try:
            expected = table_of([results_path(n, folder) for n in block.names])
        except PublishError as exc:
            problems.append(f"{where}:{block.line}: {exc}")
            continue
        if block.body.strip() != expected.strip():
            problems.append(f"{where}:{block.line}: the block of {' '.join(block.names)} differs from "
                            f"`iqa results table` of its files; paste it again:\n{expected}")
    return problems
