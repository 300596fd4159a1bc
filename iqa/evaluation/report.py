"""Reporting a bench run: each configuration's summary, results.json, episodes.json and tables.md (shaped like the
thesis's Tables 5-2 to 5-5, with the breakdown against the baseline) and the plots."""

from __future__ import annotations

import json
import statistics
from dataclasses import asdict
from pathlib import Path

from iqa.evaluation.breakdown import breakdown_tables
from iqa.evaluation.records import EPISODES_FILE, Config, Episode, Summary
from services.planner.settings import PlannerCoreSettings


def summarise(cfg: Config, split: str, eps: list[Episode], seconds: float) -> Summary:
    """Accuracy per type and overall, episode lengths, early-stop activation and its accuracy."""
    def acc(items: list[Episode]) -> float:
        return round(sum(e.answer == e.truth for e in items) / len(items), 4) if items else float("nan")

    fired = [e for e in eps if e.early_stop]
    by_type = {t: acc([e for e in eps if e.type == t]) for t in ("existence", "counting", "contains")}
    steps = [e.steps for e in eps]
    camera = "{width}x{height} at {rate_hz:g} Hz".format(**cfg.sim_settings().camera.model_dump())
    return Summary(cfg.name, split, cfg.decay_lambda, cfg.early_stop, cfg.memory_mode, cfg.perception, camera,
                   len(eps),
                   acc(eps), by_type, round(statistics.fmean(steps), 2), float(statistics.median(steps)),
                   round(statistics.fmean(e.path_length for e in eps), 3), round(len(fired) / len(eps), 4),
                   acc(fired) if fired else None, round(seconds, 1))


def write_episodes(path: Path, episodes: list[Episode]) -> None:
    """Episodes as JSON, replaced atomically (a killed run leaves the last complete file)."""
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_suffix(".tmp")
    tmp.write_text(json.dumps([asdict(e) for e in episodes]))
    tmp.replace(path)


def write_outputs(out: Path, summaries: list[Summary], episodes: list[Episode], meta: dict) -> None:
    """results.json, episodes.json and tables.md under `out`, plus the plots."""
    out.mkdir(parents=True, exist_ok=True)
    (out / "results.json").write_text(json.dumps({"meta": meta, "configurations": [asdict(s) for s in summaries]},
                                                 indent=2))
    write_episodes(out / EPISODES_FILE, episodes)
    (out / "tables.md").write_text(tables(summaries, meta) + breakdown(summaries, episodes))
    plot(out, summaries)


def tables(summaries: list[Summary], meta: dict) -> str:
    """Markdown tables shaped like the thesis's Tables 5-2 to 5-5 (one per split)."""
    lines = [f"# Benchmark results\n\n{meta.get('command', '')}\n"]
    for split in dict.fromkeys(s.split for s in summaries):
        lines += [f"\n## {split} split\n",
                  "| configuration | existence | counting | contains | overall | mean steps | median steps | "
                  "path (m) | early stop rate | accuracy when fired | episodes |",
                  "|---|---|---|---|---|---|---|---|---|---|---|"]
        for s in (x for x in summaries if x.split == split):
            a = s.accuracy_by_type
            fired = "–" if s.early_stop_accuracy is None else f"{s.early_stop_accuracy:.3f}"
            lines.append(f"| {s.config} | {a['existence']:.3f} | {a['counting']:.3f} | {a['contains']:.3f} | "
                         f"{s.accuracy:.3f} | {s.mean_steps:.1f} | {s.median_steps:.0f} | {s.mean_path_length:.2f} | "
                         f"{s.early_stop_rate:.2f} | {fired} | {s.episodes} |")
    return "\n".join(lines) + "\n"


def baselines_of(summaries: list[Summary]) -> dict[tuple[str, str], str]:
    """(split, memory configuration) -> the memoryless baseline seen through the same perception."""
    out = {}
    for s in summaries:
        if s.config == "oracle floor" or s.decay_lambda >= 1.0:
            continue
        base = next((b.config for b in summaries if b.split == s.split and b.perception == s.perception
                     and b.decay_lambda >= 1.0 and b.config != "oracle floor"), None)
        if base is not None:
            out[s.split, s.config] = base
    return out


def breakdown(summaries: list[Summary], episodes: list[Episode]) -> str:
    """Markdown: each memory configuration's steps against its baseline by task position and by question type
    and answer (`iqa.evaluation.breakdown`), and the wrong answers."""
    first = PlannerCoreSettings().early_stop_min_tasks
    return "\n## Steps against the baseline, by task position and by question\n" + \
        breakdown_tables(episodes, baselines_of(summaries), first)


def plot(out: Path, summaries: list[Summary]) -> None:
    """Accuracy and mean episode length against λ, with and without early stop, per split."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 2, figsize=(10, 4))
    for split in dict.fromkeys(s.split for s in summaries):
        for es in (False, True):
            rows = sorted((s for s in summaries if s.split == split and "oracle" not in s.config
                           and (s.early_stop == es or s.decay_lambda >= 1.0)), key=lambda s: s.decay_lambda)
            if not rows:
                continue
            lam = [s.decay_lambda for s in rows]
            label = f"{split}, early stop {'on' if es else 'off'}"
            axes[0].plot(lam, [s.accuracy for s in rows], marker="o", label=label)
            axes[1].plot(lam, [s.mean_steps for s in rows], marker="o", label=label)
    for ax, title in zip(axes, ("accuracy", "mean episode length (steps)"), strict=True):
        ax.set_xlabel("λ (1 = no memory)")
        ax.set_title(title)
        ax.invert_xaxis()
        ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(out / "accuracy_steps_vs_lambda.png", dpi=110)
    plt.close(fig)


