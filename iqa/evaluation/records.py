"""What a bench run is made of and what it records: its configurations (and the option text that changes them),
its episodes and its per-configuration summaries.

Plain records and their parsing only: building a configuration's settings reads no environment variable, so a
run is described by its options alone (DESIGN §7).
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import TYPE_CHECKING

from pydantic import BaseModel, ValidationError

from services.planner.settings import PlannerCoreSettings
from services.sim_bridge.settings import CameraSettings, SimCoreSettings

if TYPE_CHECKING:
    from iqa.evaluation.stack_settings import LocalMappingSettings
    from services.mapping.settings import SemanticSettings
    from services.perception.settings import DetectorSettings

LAMBDAS = (1.0, 0.75, 0.5, 0.25)
EPISODES_FILE = "episodes.json"  # a run's episodes, rewritten as its jobs finish


def parse_camera(text: str) -> tuple[int, int]:
    """ "WxH" as (width, height); ValueError on anything else."""
    try:
        width, height = (int(v) for v in text.lower().split("x"))
        CameraSettings(width=width, height=height)
    except (ValueError, ValidationError):
        raise ValueError(f"a camera is WIDTHxHEIGHT (each at least 8), got {text!r}") from None
    return width, height


@dataclass(frozen=True)
class Config:
    """One benchmark configuration (λ = 1 is the memoryless baseline; "oracle" is the floor)."""

    decay_lambda: float
    early_stop: bool
    memory_mode: str = "thesis"
    decay_mode: str = "uniform"
    perception: str = "oracle"
    agent: str = "semantic"
    policy: tuple[tuple[str, str], ...] = ()  # planner policy settings changed from their defaults
    semantic: tuple[tuple[str, str], ...] = ()  # semantic map settings changed from their defaults
    camera: str = ""  # "WxH" of the simulated camera ("": the robot's, as the sim bridge's settings say)
    camera_hz: float | None = None  # frames per second of the simulated camera (None: the sim bridge's)
    detector: tuple[tuple[str, str], ...] = ()  # the detector's settings changed from their defaults

    @property
    def name(self) -> str:
        """A short label."""
        if self.agent == "oracle":
            return "oracle floor"
        name = f"λ={self.decay_lambda:g} ES={'on' if self.early_stop else 'off'} {self.memory_mode}"
        if self.agent == "habits":
            name = "oracle habits"
        name = name if self.perception == "oracle" else f"{name} {self.perception}"
        changes = (*self.policy, *self.semantic, *self.detector)
        return " ".join([name, *(f"{k}={v}" for k, v in changes)])

    def sim_settings(self) -> SimCoreSettings:
        """The simulator of this configuration, with its camera."""
        sim = SimCoreSettings()
        changes: dict[str, float] = {} if self.camera_hz is None else {"rate_hz": self.camera_hz}
        if self.camera:
            changes["width"], changes["height"] = parse_camera(self.camera)
        return sim.model_copy(update={"camera": CameraSettings.model_validate({**sim.camera.model_dump(), **changes})})

    def planner_settings(self) -> PlannerCoreSettings:
        """The planner's policy of this configuration: its memory and early stop, and the changed settings."""
        use_memory = self.decay_lambda < 1.0 and self.memory_mode != "none"
        return PlannerCoreSettings.model_validate({**dict(self.policy), "use_memory": use_memory,
                                                   "decay_lambda": self.decay_lambda,
                                                   "early_stop": self.early_stop})

    def semantic_settings(self) -> SemanticSettings:
        """The live semantic map's settings of this configuration (its changed confirmation rules)."""
        from services.mapping.settings import SemanticSettings

        return SemanticSettings.model_validate(dict(self.semantic))

    def mapping_settings(self) -> LocalMappingSettings:
        """The in-process mapping of this configuration: its semantic map and its memory's mode and decay."""
        from iqa.evaluation.stack_settings import LocalMappingSettings
        from services.mapping.settings import MemorySettings

        return LocalMappingSettings(semantic=self.semantic_settings(),
                                    memory=MemorySettings(mode=self.memory_mode, decay_lambda=self.decay_lambda,
                                                          decay_mode=self.decay_mode))

    def detector_settings(self) -> DetectorSettings:
        """The detector of this configuration's perception, with its changed settings."""
        return detector_settings(self.perception, self.detector)


def detector_settings(perception: str, changes: tuple[tuple[str, str], ...] = ()) -> DetectorSettings:
    """The detector a perception names ("oracle", "learned"), with changed settings."""
    from services.perception.settings import DetectorSettings  # imports torch: only where a detector is made

    return DetectorSettings.model_validate({**dict(changes), "detector": perception})


CONFIG_FIELDS = frozenset({"use_memory", "decay_lambda", "early_stop"})  # set by a configuration, not by --policy
ORACLE_DETECTOR_FIELDS = frozenset({"min_pixels"})  # what the oracle detector reads (make_detector); the learned
# one reads every detector setting


def parse_changes(text: str, model: type[BaseModel], what: str, option: str,
                  fixed: frozenset[str] = frozenset(), set_by: str = "--lambdas, --only"
                  ) -> tuple[tuple[str, str], ...]:
    """`name=value,...` changes to a settings model's fields; ValueError naming what is wrong (unknown name,
    a field each configuration sets (through the options `set_by`), a bad value)."""
    pairs = []
    for item in (i.strip() for i in text.split(",")):
        if not item:
            continue
        key, sep, value = item.partition("=")
        key, value = key.strip(), value.strip()
        if not sep or not key or not value:
            raise ValueError(f"{what} changes are name=value, got {item!r}")
        if key in fixed:
            raise ValueError(f"{key} is set by each configuration ({set_by}), not by {option}")
        if key not in model.model_fields:
            raise ValueError(f"unknown {what} setting {key!r}; known: "
                             f"{', '.join(sorted(set(model.model_fields) - fixed))}")
        pairs.append((key, value))
    try:
        model.model_validate(dict(pairs))
    except ValidationError as exc:
        raise ValueError(f"bad {what}: {exc.errors()[0]['loc'][0]}: {exc.errors()[0]['msg']}") from exc
    return tuple(pairs)


def parse_policy(text: str) -> tuple[tuple[str, str], ...]:
    """`name=value,...` planner policy changes (`iqa bench --policy`)."""
    return parse_changes(text, PlannerCoreSettings, "planner policy", "--policy", CONFIG_FIELDS)


def parse_semantic(text: str) -> tuple[tuple[str, str], ...]:
    """`name=value,...` semantic map changes (`iqa bench --semantic`), e.g. its confirmation rules."""
    from services.mapping.settings import SemanticSettings

    return parse_changes(text, SemanticSettings, "semantic map", "--semantic")


def parse_detector(text: str) -> tuple[tuple[str, str], ...]:
    """`name=value,...` detector changes (`iqa bench --detector`), e.g. the learned detector's score threshold
    or weights file (which must exist)."""
    from services.perception.settings import DetectorSettings

    pairs = parse_changes(text, DetectorSettings, "detector", "--detector", frozenset({"detector"}), "--perception")
    weights = dict(pairs).get("weights")
    if weights is not None and not Path(weights).is_file():
        raise ValueError(f"bad detector: weights: no file {weights}")
    return pairs


def with_detector(cfg: Config, changes: tuple[tuple[str, str], ...]) -> Config:
    """The configuration with the detector changes its perception's detector reads (none for the oracle
    floor)."""
    if cfg.agent == "oracle":
        return cfg
    read = [(k, v) for k, v in changes if cfg.perception == "learned" or k in ORACLE_DETECTOR_FIELDS]
    return replace(cfg, detector=tuple(read))


def default_configs(lambdas: Iterable[float] = LAMBDAS, memory_mode: str = "thesis") -> list[Config]:
    """Every λ with and without early stop (once for λ = 1, where early stop never fires) and the oracle."""
    out = []
    for lam in lambdas:
        for es in ((False,) if lam >= 1.0 else (False, True)):
            out.append(Config(lam, es, memory_mode))
    out.append(Config(1.0, False, memory_mode, agent="oracle"))
    return out


def learned_configs(memory_mode: str = "thesis", decay_lambda: float = 0.5) -> list[Config]:
    """The memoryless baseline and one λ with early stop, seen through the learned detector."""
    return [Config(1.0, False, memory_mode, perception="learned"),
            Config(decay_lambda, True, memory_mode, perception="learned")]


CONFIG_KINDS = ("baseline", "memory", "early-stop", "oracle", "learned", "habits")
HABITS_CEILING = Config(0.25, True, "none", agent="habits")  # the place presence known, no memory (`--only habits`)


def config_kind(cfg: Config) -> set[str]:
    """What a configuration is: the oracle floor, the memoryless baseline or a memory row (with early stop or
    not), and its perception."""
    if cfg.agent == "habits":
        return {"habits"} | ({"learned"} if cfg.perception == "learned" else set())
    kinds = {"oracle"} if cfg.agent == "oracle" else ({"baseline"} if cfg.decay_lambda >= 1.0 else {"memory"})
    if cfg.early_stop and "memory" in kinds:
        kinds.add("early-stop")
    if cfg.perception == "learned":
        kinds.add("learned")
    return kinds


def select_configs(configs: list[Config], kinds: Iterable[str]) -> list[Config]:
    """The configurations of any of the kinds (baseline, memory, early-stop, oracle, learned, habits); ValueError
    on others."""
    wanted = set(kinds)
    unknown = wanted - set(CONFIG_KINDS)
    if unknown:
        raise ValueError(f"unknown configuration kinds {sorted(unknown)}; known: {', '.join(CONFIG_KINDS)}")
    return [c for c in configs if config_kind(c) & wanted]


@dataclass
class Episode:
    """One answered task."""

    config: str
    split: str
    home: str
    index: int
    type: str
    answer: str
    truth: str
    steps: int
    path_length: float
    sim_time: float
    early_stop: bool


@dataclass
class Summary:
    """One configuration's record in results.json."""

    config: str
    split: str
    decay_lambda: float
    early_stop: bool
    memory_mode: str
    perception: str
    camera: str
    episodes: int
    accuracy: float
    accuracy_by_type: dict[str, float]
    mean_steps: float
    median_steps: float
    mean_path_length: float
    early_stop_rate: float
    early_stop_accuracy: float | None
    seconds: float = 0.0
    extra: dict = field(default_factory=dict)
