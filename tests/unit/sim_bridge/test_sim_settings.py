"""The sim core's settings are a plain model; the service's settings add the env and the node's fields."""

from __future__ import annotations

import pytest
from pydantic import ValidationError

from bus.settings import load_settings
from services.sim_bridge.settings import SimBridgeSettings, SimCoreSettings
from support.core_settings import assert_service_extends_core


def test_env_reaches_the_service_settings_not_the_core_settings(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("IQA_SIM_BRIDGE_CAMERA__RATE_HZ", "10")
    monkeypatch.setenv("IQA_SIM_BRIDGE_PHYSICS_HZ", "200")
    monkeypatch.setenv("IQA_SIM_BRIDGE_MODE", "lockstep")
    service = SimBridgeSettings()
    assert (service.camera.rate_hz, service.physics_hz, service.mode) == (10.0, 200.0, "lockstep")
    core = SimCoreSettings()
    assert (core.camera.rate_hz, core.physics_hz) == (5.0, 100.0)
    assert service.core().camera.rate_hz == 10.0  # the node's copy carries what the service resolved


def test_the_service_settings_are_core_settings_with_the_same_defaults() -> None:
    service, core = assert_service_extends_core(SimBridgeSettings, SimCoreSettings)
    assert core.camera is not service.camera  # a copy: the node's settings and the core's do not alias


def test_yaml_keys_of_core_and_node_fields_still_load(tmp_path) -> None:
    path = tmp_path / "sim.yaml"
    path.write_text("camera:\n  rate_hz: 2.5\ngrasp_radius: 0.08\narrangement_seed: null\n")
    s = load_settings(SimBridgeSettings, path)
    assert (s.camera.rate_hz, s.grasp_radius, s.arrangement_seed) == (2.5, 0.08, None)


def test_both_refuse_unknown_fields_and_the_core_refuses_the_nodes() -> None:
    with pytest.raises(ValidationError):
        SimBridgeSettings(nonsense=1)
    with pytest.raises(ValidationError):
        SimCoreSettings(mode="lockstep")
