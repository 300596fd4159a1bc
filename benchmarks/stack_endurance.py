"""The whole stack over many questions: a soak (memory, descriptors, threads, tokens, WAL per minute) or a
restart storm (a seeded SIGKILL of a random process every so often while questions run).

Starts the real stack with `iqa up` (lockstep, oracle eyes unless --learned) on a private loopback port, asks
questions about seeded arrangements of the default home through `qa/ask`, and checks each answer against the
arrangement's truth; the soak also runs its first `--compare-fast` tasks on the fast path (the same cores in one
process, the same memory growing task by task) and counts the episodes that match answer and steps. Prints one
JSON report; --out also writes it, and rewrites it at every sample, so a run stopped early keeps its numbers.

  python benchmarks/stack_endurance.py soak --questions 200
  python benchmarks/stack_endurance.py storm --minutes 60 --kill-every 60
"""

from __future__ import annotations

import argparse
import json
import os
import random
import signal
import socket
import sqlite3
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

from common import command_line, machine

from bus.client import StackClient
from bus.liveliness import TokenWatch
from bus.session import Bus, BusError
from bus.settings import BusSettings
from iqa.evaluation.truth import true_answer
from schemas import registry
from schemas.registry import SERVICE_PROCESSES, ServiceName
from schemas.types import new
from services.planner.question import parse_question
from world.arrangement import arrangement_to_dict, sample_arrangement
from world.scene import DEFAULT_SCENE, load_scene

ROOT = Path(__file__).resolve().parents[1]
IQA = [sys.executable, "-m", "iqa.cli"]
QUESTIONS = ("Is there an apple in the room?", "How many spoons are there in the room?",
             "Is there a mug in the microwave?", "Is there a bowl in the sink?", "How many eggs are there in the room?",
             "Is there a tomato in the fridge?")
ASK_TIMEOUT = 600.0


def free_endpoint() -> str:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return f"tcp/127.0.0.1:{s.getsockname()[1]}"


def pids(endpoint: str, run_dir: Path) -> dict[str, int]:
    out = subprocess.run([*IQA, "status", "--endpoint", endpoint, "--run-dir", str(run_dir), "--json"],
                         capture_output=True, text=True, cwd=ROOT, check=False, timeout=60)
    return {r["name"]: int(r["pid"]) for r in json.loads(out.stdout)} if out.returncode == 0 else {}


def soak_task(scene, index: int) -> tuple[str, object]:
    """The soak's question and arrangement number `index`."""
    return QUESTIONS[index % len(QUESTIONS)], sample_arrangement(scene, 1000 + index)


def fast_path(n: int) -> list[dict]:
    """The soak's first n tasks on the fast path with the stack's default settings and a growing memory."""
    from iqa.evaluation.localstack import LocalStack
    from services.mapping.memory import MemorialMap
    from services.perception.detector import OracleDetector
    from services.planner.episode import EpisodeRunner
    from services.planner.settings import PlannerCoreSettings

    scene, settings = load_scene(DEFAULT_SCENE), PlannerCoreSettings()
    stack = LocalStack(scene, detector=OracleDetector())
    stack.use_memory(MemorialMap.empty(stack.mapping.semantic.probs.shape, settings.decay_lambda))
    episodes = []
    for i in range(n):
        text, arrangement = soak_task(scene, i)
        stack.load(arrangement)
        r = EpisodeRunner(stack.layout, stack, settings).run(parse_question(text), text, f"soak-{i}")
        stack.finish()
        episodes.append({"index": i, "answer": r.answer, "steps": int(r.steps)})
    return episodes


def earlier_outcomes(path: Path) -> list[dict]:
    """The outcomes of an earlier soak report; a report without them (a partial one) gives the truth for the
    questions answered right and its wrong answers (no step counts)."""
    report = json.loads(path.read_text())
    if "outcomes" in report:
        return report["outcomes"]
    scene, wrong = load_scene(DEFAULT_SCENE), {w["index"]: w for w in report["wrong"]}
    out = []
    for i in range(report["questions"]):
        text, arrangement = soak_task(scene, i)
        out.append(wrong.get(i) or {"index": i, "answer": true_answer(parse_question(text), arrangement)})
    return out


def compare_fast(outcomes: list[dict], n: int) -> dict:
    """Which of the first n bus answers (and step counts) equal the fast path's."""
    fast = fast_path(min(n, len(outcomes)))
    def same(f: dict, o: dict) -> bool:
        return f["answer"] == o.get("answer") and ("steps" not in o or f["steps"] == o["steps"])

    differ = [{"index": f["index"], "fast": [f["answer"], f["steps"]], "bus": [o.get("answer"), o.get("steps")]}
              for f, o in zip(fast, outcomes, strict=False) if not same(f, o)]
    return {"compared": len(fast), "equal": len(fast) - len(differ), "steps_compared": all(
        "steps" in o for o in outcomes[:len(fast)]), "differ": differ, "fast_path": fast}


def proc_stats(pid: int) -> dict[str, int]:
    """RSS (kB), open descriptors and threads of a process, from /proc."""
    status = dict(line.split(":", 1) for line in Path(f"/proc/{pid}/status").read_text().splitlines() if ":" in line)
    return {"rss_kb": int(status["VmRSS"].split()[0]), "threads": int(status["Threads"]),
            "fds": len(os.listdir(f"/proc/{pid}/fd"))}


class Asker:
    """Asks seeded questions about seeded arrangements and keeps every outcome."""

    def __init__(self, bus: Bus, seed: int) -> None:
        self.bus, self.scene, self.rng = bus, load_scene(DEFAULT_SCENE), random.Random(seed)
        self.outcomes: list[dict] = []
        self.watch = TokenWatch(bus, list(SERVICE_PROCESSES))

    def ask_one(self, index: int) -> dict:
        text, arrangement = soak_task(self.scene, index)
        truth = true_answer(parse_question(text), arrangement)
        t0 = time.monotonic()
        outcome = {"index": index, "question": text, "truth": truth}
        try:
            StackClient(self.bus, timeout=120).reset(arrangement=arrangement_to_dict(arrangement))
            r = self.bus.call(ServiceName.ASK, new(f"{registry.ASK_QUESTION}_Request", question=text, task_id=""),
                              ASK_TIMEOUT)
            outcome.update(answer=r.answer, right=r.success and r.answer == truth, steps=int(r.steps))
        except BusError as exc:
            outcome.update(error=str(exc)[:300])
            self.watch.wait_all(120)  # as a user would: ask again once the stack is whole
        outcome["seconds"] = round(time.monotonic() - t0, 2)
        self.outcomes.append(outcome)
        return outcome


def store_seqs(store: Path) -> list[int]:
    with sqlite3.connect(f"file:{store}?mode=ro", uri=True, timeout=30) as db:
        return [row[0] for row in db.execute("SELECT seq FROM tasks ORDER BY seq")]


def sample(endpoint: str, run_dir: Path, bus: Bus, store: Path, t0: float) -> dict:
    row: dict = {"t": round(time.monotonic() - t0, 1), "tokens": len(bus.alive_processes())}
    wal = store.with_name(store.name + "-wal")
    row["wal_bytes"] = wal.stat().st_size if wal.exists() else 0
    for name, pid in pids(endpoint, run_dir).items():
        try:
            row[name] = proc_stats(pid)
        except (OSError, KeyError):
            row[name] = None
    return row


def soak(args: argparse.Namespace, endpoint: str, run_dir: Path, bus: Bus, store: Path) -> dict:
    asker, samples = Asker(bus, args.seed), []
    asker.watch.wait_all(60)  # the first sample counts the tokens once this session has heard them
    t0, next_sample = time.monotonic(), 0.0
    for i in range(args.questions):
        if time.monotonic() - t0 >= next_sample:
            samples.append(sample(endpoint, run_dir, bus, store, t0))
            next_sample += args.sample_every
            write(args, {"partial": True, "samples": samples, "outcomes": asker.outcomes,
                         **summary(asker.outcomes, store)})
        asker.ask_one(i)
        if i == min(9, args.questions - 1):
            samples.append({**sample(endpoint, run_dir, bus, store, t0), "after_tasks": i + 1})
    samples.append(sample(endpoint, run_dir, bus, store, t0))
    after10 = next(s for s in samples if "after_tasks" in s)
    growth = {name: round((samples[-1][name]["rss_kb"] - after10[name]["rss_kb"]) / 1024, 1)
              for name in ("router", *SERVICE_PROCESSES) if samples[-1].get(name) and after10.get(name)}
    return {"samples": samples, "rss_growth_mb_after_10_tasks": growth,
            "tokens": sorted({s["tokens"] for s in samples}), "outcomes": asker.outcomes,
            **summary(asker.outcomes, store)}


def storm(args: argparse.Namespace, endpoint: str, run_dir: Path, bus: Bus, store: Path) -> dict:
    asker, kills, stop = Asker(bus, args.seed), [], threading.Event()
    rng = random.Random(args.seed)

    def killer() -> None:
        while not stop.wait(args.kill_every):
            name = rng.choice(["router", *SERVICE_PROCESSES])
            pid = pids(endpoint, run_dir).get(name)
            if pid:
                os.kill(pid, signal.SIGKILL)
                kills.append({"t": round(time.monotonic() - t0, 1), "process": name})

    t0 = time.monotonic()
    thread = threading.Thread(target=killer, daemon=True)
    thread.start()
    i = 0
    while time.monotonic() - t0 < args.minutes * 60:
        asker.ask_one(i)
        i += 1
        write(args, {"partial": True, "kills": kills, **summary(asker.outcomes, store)})
    stop.set()
    thread.join()
    return {"kills": kills, **summary(asker.outcomes, store)}


def summary(outcomes: list[dict], store: Path) -> dict:
    seqs = store_seqs(store)
    answered = [o for o in outcomes if "answer" in o]
    return {"questions": len(outcomes), "right": sum(o.get("right", False) for o in outcomes),
            "wrong": [o for o in answered if not o["right"]], "errors": [o for o in outcomes if "error" in o],
            "longest_seconds": max((o["seconds"] for o in outcomes), default=0.0),
            "store_tasks": len(seqs), "store_contiguous": seqs == list(range(1, len(seqs) + 1))}


def write(args: argparse.Namespace, report: dict) -> None:
    """The report so far into --out (if given), with the command, machine and date."""
    if args.out:
        head = {"benchmark": f"stack_endurance {args.mode}", "command": command_line(), "machine": machine(),
                "date": time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime())}
        args.out.write_text(json.dumps({**head, **report}, indent=1) + "\n")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("mode", choices=("soak", "storm"))
    parser.add_argument("--questions", type=int, default=200, help="soak: questions in a row")
    parser.add_argument("--sample-every", type=float, default=60.0, help="soak: seconds between samples")
    parser.add_argument("--minutes", type=float, default=60.0, help="storm: how long questions run")
    parser.add_argument("--kill-every", type=float, default=60.0, help="storm: seconds between kills")
    parser.add_argument("--seed", type=int, default=36)
    parser.add_argument("--learned", action="store_true", help="the learned detector instead of the oracle")
    parser.add_argument("--compare-fast", type=int, default=20, help="soak: tasks also run on the fast path")
    parser.add_argument("--fast-only", type=Path, help="soak: only the fast-path comparison, against the outcomes "
                        "of this earlier report (or the right answers and wrong ones of a partial one)")
    parser.add_argument("--out", type=Path)
    args = parser.parse_args()
    if args.fast_only:
        print(json.dumps(compare_fast(earlier_outcomes(args.fast_only), args.compare_fast), indent=1))
        return
    endpoint = free_endpoint()
    tmp = Path(tempfile.mkdtemp(prefix="iqa-endurance-"))
    run_dir, store = tmp / "stack", tmp / "memory.sqlite"
    env = {**os.environ, "IQA_SIM_BRIDGE_MODE": "lockstep", "IQA_MAPPING_MEMORY__STORE": str(store),
           **({} if args.learned else {"IQA_PERCEPTION_DETECTOR": "oracle"})}
    up = subprocess.run([*IQA, "up", "--endpoint", endpoint, "--run-dir", str(run_dir)], env=env, cwd=ROOT,
                        capture_output=True, text=True, check=False)
    if up.returncode != 0:
        sys.exit(up.stderr)
    started = time.monotonic()
    try:
        with Bus(BusSettings(endpoint=endpoint), "endurance") as bus:
            run = soak if args.mode == "soak" else storm
            result = run(args, endpoint, run_dir, bus, store)
    finally:
        subprocess.run([*IQA, "down", "--endpoint", endpoint, "--run-dir", str(run_dir)], cwd=ROOT,
                       capture_output=True, check=False)
    result["wall_minutes"] = round((time.monotonic() - started) / 60, 1)
    write(args, result)  # before the fast path runs: its numbers are the stack's
    if args.mode == "soak" and args.compare_fast > 0 and not args.learned:
        result["fast_path"] = compare_fast(result["outcomes"], args.compare_fast)
        write(args, result)
    print(json.dumps(result, indent=1))


if __name__ == "__main__":
    main()
