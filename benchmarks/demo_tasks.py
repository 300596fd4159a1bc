"""The demo's nine tasks on the fast path: the thesis's three questions over three arrangements of the default
home, in the demo's order, the memory growing task by task, with any detector and planner policy.

    python benchmarks/demo_tasks.py --out runs/demo-fast.json
    python benchmarks/demo_tasks.py --detector weights=services/perception/weights/detector-close.pt \\
        --policy look_closer=true,look_when=unsure --out runs/demo-fast-close.json

Runs the same cores as the stack the demo starts (`iqa/evaluation/localstack.py`), with the robot's settings
by default (the learned detector, the sim bridge's camera, λ = 0.5 with early stop, memory mode thesis), and
prints each answer beside the truth with the steps and the objects the live map counted.
"""

from __future__ import annotations

import argparse
import json
import time
from dataclasses import asdict
from pathlib import Path

from iqa.demo import QUESTIONS, DemoRow
from iqa.evaluation.records import Config, parse_detector, parse_policy
from iqa.evaluation.runner import config_stack
from iqa.evaluation.truth import true_answer
from services.planner.episode import EpisodeRunner
from services.planner.layout import HomeLayout
from services.planner.question import parse_question
from world.arrangement import Arrangement, sample_arrangement
from world.scene import DEFAULT_SCENE, load_scene
from world.vocabulary import CLASS_IDS


def tracks_against_truth(stack, cls: str, arrangement: Arrangement) -> str:
    """The live map's counted tracks of a class beside the class's true instances (x, y in metres)."""
    tracks = stack.mapping.semantic.tracks(CLASS_IDS[cls])
    seen = ", ".join(f"({t.position[0]:.2f}, {t.position[1]:.2f}) {t.observations}/{t.in_view}" for t in tracks)
    true = ", ".join(f"({o.x:.2f}, {o.y:.2f}) {o.receptacle}" for o in arrangement.objects if o.cls == cls)
    return f"  {cls} tracks: {seen or 'none'}\n  {cls} true: {true or 'none'}"


def run(cfg: Config, arrangements: int) -> list[tuple[DemoRow, float]]:
    """The demo's tasks in order on one stack whose memory grows, each with its wall seconds."""
    scene = load_scene(DEFAULT_SCENE)
    stack = config_stack(scene, HomeLayout(scene), cfg)
    rows: list[tuple[DemoRow, float]] = []
    for seed in range(arrangements):
        arrangement = sample_arrangement(scene, seed)
        for question in QUESTIONS:
            t0 = time.perf_counter()
            stack.load(arrangement)
            parsed = parse_question(question)
            r = EpisodeRunner(stack.layout, stack, cfg.planner_settings()).run(parsed, question, f"demo-{len(rows)}")
            print(tracks_against_truth(stack, parsed.object, arrangement), flush=True)
            stack.finish(stack.found_in(r.looked))
            row = DemoRow(len(rows) + 1, seed, question, r.answer, true_answer(parsed, arrangement), r.steps,
                          r.early_stop, r.sim_time)
            rows.append((row, round(time.perf_counter() - t0, 1)))
            print(f"task {row.task}: {question} -> {row.answer} (truth {row.truth}, {row.steps} steps"
                  f"{', early stop' if row.early_stop else ''}, {rows[-1][1]:.0f} s)", flush=True)
    return rows


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--perception", default="learned", choices=("learned", "oracle"))
    ap.add_argument("--detector", default=None, help="detector settings changed, name=value,...")
    ap.add_argument("--policy", default=None, help="planner policy settings changed, name=value,...")
    ap.add_argument("--decay-lambda", type=float, default=0.5, help="1 runs without memory")
    ap.add_argument("--no-early-stop", action="store_true")
    ap.add_argument("--arrangements", type=int, default=3)
    ap.add_argument("--out", type=Path, required=True)
    a = ap.parse_args()
    cfg = Config(a.decay_lambda, not a.no_early_stop and a.decay_lambda < 1.0, perception=a.perception,
                 policy=parse_policy(a.policy) if a.policy else (),
                 detector=parse_detector(a.detector) if a.detector else ())
    t0 = time.perf_counter()
    rows = run(cfg, a.arrangements)
    right = sum(r.answer == r.truth for r, _ in rows)
    mean_steps = sum(r.steps for r, _ in rows) / len(rows)
    print(f"{cfg.name}: {right} of {len(rows)} right at {mean_steps:.1f} mean steps "
          f"({time.perf_counter() - t0:.0f} s)")
    a.out.parent.mkdir(parents=True, exist_ok=True)
    a.out.write_text(json.dumps({"config": cfg.name, "right": right, "tasks": len(rows), "mean_steps": mean_steps,
                                 "rows": [{**asdict(r), "seconds": seconds} for r, seconds in rows]}, indent=2))


if __name__ == "__main__":
    main()
