"""`iqa demo`: the main job on the default home.

Starts the stack (lockstep) under the process manager, then for several arrangements drawn from the
home's habits asks the thesis's three questions, prints each answer beside the truth with its steps
and whether early stop fired, records everything to a rerun file, draws the memorial maps of the
asked classes over the tasks, and stops the stack.
"""

from __future__ import annotations

import json
import os
import time
from dataclasses import dataclass
from pathlib import Path

from bus.client import StackClient
from bus.liveliness import TokenWatch
from bus.session import Bus
from bus.settings import BusSettings
from iqa import launch
from iqa.evaluation.truth import true_answer
from iqa.memoryviz import memorial_sequence_png
from iqa.record import Recorder
from schemas import registry
from schemas.registry import ServiceName
from schemas.types import new
from services.planner.question import parse_question
from world.arrangement import arrangement_to_dict, sample_arrangement
from world.scene import DEFAULT_SCENE, load_scene

QUESTIONS = ("Is there an apple in the room?", "How many spoons are there in the room?",
             "Is there a mug in the microwave?")


@dataclass(frozen=True)
class DemoRow:
    """One answered question."""

    task: int
    arrangement: int
    question: str
    answer: str
    truth: str
    steps: int
    early_stop: bool
    sim_time: float


def ask(bus: Bus, question: str, task_id: str) -> object:
    """One question through the planner's service."""
    return bus.call(ServiceName.ASK, new(f"{registry.ASK_QUESTION}_Request", question=question, task_id=task_id), 900)


def run_demo(settings: BusSettings, out_dir: Path, run_dir: Path, arrangements: int = 3,
             progress=print) -> list[DemoRow]:
    """Bring the stack up, answer the questions over the arrangements while recording, bring it down."""
    stack = launch.load_stack()
    out_dir.mkdir(parents=True, exist_ok=True)
    scene = load_scene(DEFAULT_SCENE)
    os.environ["IQA_SIM_BRIDGE_MODE"] = "lockstep"
    launch.start(stack, settings, run_dir)
    sup = launch.Supervisor(run_dir)
    rows: list[DemoRow] = []
    try:
        with Bus(settings, "iqa_demo") as bus:
            watch = TokenWatch(bus, stack.services)
            missing = watch.wait_all(90)
            watch.close()
            if missing:
                raise launch.LaunchError(f"not up: {', '.join(sorted(missing))} (logs in {run_dir})")
            client = StackClient(bus)
            recorder = Recorder(bus, out_dir / "demo.rrd")
            task = 0
            for seed in range(arrangements):
                arrangement = sample_arrangement(scene, seed)
                for question in QUESTIONS:
                    task += 1
                    client.reset(arrangement=arrangement_to_dict(arrangement))
                    t0 = time.perf_counter()
                    r = ask(bus, question, f"demo-{task}")
                    if not r.success:
                        raise RuntimeError(f"{question}: {r.message}")
                    truth = true_answer(parse_question(question), arrangement)
                    row = DemoRow(task, seed, question, r.answer, truth, r.steps, r.early_stop, r.sim_time)
                    rows.append(row)
                    progress(f"task {task}: {question} -> {r.answer} (truth {truth}, {r.steps} steps, "
                             f"{time.perf_counter() - t0:.0f} s)")
            recorder.close()
    finally:
        sup.shutdown()
    store = run_dir / "memory.sqlite"
    for cls in ("apple", "spoon", "mug"):
        memorial_sequence_png(store, "default", cls, 0.5, out_dir / f"memorial_{cls}.png", last=9, scene=scene)
    (out_dir / "answers.json").write_text(json.dumps([r.__dict__ for r in rows], indent=2))
    return rows


def table(rows: list[DemoRow]) -> str:
    """The answers as a Markdown table with accuracy and mean steps."""
    lines = ["| task | arrangement | question | answer | truth | steps | early stop |",
             "|---|---|---|---|---|---|---|"]
    for r in rows:
        ok = "" if r.answer == r.truth else " ✗"
        lines.append(f"| {r.task} | {r.arrangement} | {r.question} | {r.answer}{ok} | {r.truth} | {r.steps} | "
                     f"{'yes' if r.early_stop else 'no'} |")
    right = sum(r.answer == r.truth for r in rows)
    mean = sum(r.steps for r in rows) / max(len(rows), 1)
    lines.append(f"\naccuracy {right}/{len(rows)}, mean episode length {mean:.1f} steps")
    return "\n".join(lines)
