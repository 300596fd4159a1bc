"""The detector's settings are a plain model; the service's settings add the env and the node's fields."""

from __future__ import annotations

import pytest
from pydantic import ValidationError

from bus.settings import load_settings
from services.perception.detector import OracleDetector, make_detector
from services.perception.settings import DetectorSettings, PerceptionSettings
from support.core_settings import assert_service_extends_core


def test_env_reaches_the_service_settings_not_the_detector_settings(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("IQA_PERCEPTION_DETECTOR", "oracle")
    monkeypatch.setenv("IQA_PERCEPTION_MIN_PIXELS", "9")
    monkeypatch.setenv("IQA_PERCEPTION_PENDING_FRAMES", "7")
    service = PerceptionSettings()
    assert (service.detector, service.min_pixels, service.pending_frames) == ("oracle", 9, 7)
    core = DetectorSettings()
    assert (core.detector, core.min_pixels) == ("learned", 4)
    detector = make_detector(service.core())
    assert isinstance(detector, OracleDetector) and detector.min_pixels == 9


def test_the_service_settings_are_detector_settings_with_the_same_defaults() -> None:
    assert_service_extends_core(PerceptionSettings, DetectorSettings)


def test_yaml_keys_of_detector_and_node_fields_still_load(tmp_path) -> None:
    path = tmp_path / "perception.yaml"
    path.write_text("score_threshold: 0.6\npending_frames: 9\n")
    s = load_settings(PerceptionSettings, path)
    assert (s.score_threshold, s.pending_frames) == (0.6, 9)


def test_both_refuse_unknown_fields_and_the_detector_refuses_the_nodes() -> None:
    with pytest.raises(ValidationError):
        PerceptionSettings(nonsense=1)
    with pytest.raises(ValidationError):
        DetectorSettings(pending_frames=3)
