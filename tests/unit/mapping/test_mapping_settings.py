"""The mapping core's settings are a plain model; the service's settings add the env and the node's fields."""

from __future__ import annotations

import pytest
from pydantic import ValidationError

from bus.settings import load_settings
from services.mapping.core import home_grids
from services.mapping.settings import MappingCoreSettings, MappingSettings
from support.core_settings import assert_service_extends_core


def test_env_reaches_the_service_settings_not_the_core_settings(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("IQA_MAPPING_GRID__MARGIN", "0.75")
    monkeypatch.setenv("IQA_MAPPING_COVERAGE_RANGE", "3.5")
    monkeypatch.setenv("IQA_MAPPING_MEMORY__MODE", "none")
    service = MappingSettings()
    assert (service.grid.margin, service.coverage_range, service.memory.mode) == (0.75, 3.5, "none")
    core = MappingCoreSettings()
    assert (core.grid.margin, core.coverage_range) == (0.5, 2.0)
    assert home_grids(core, 4.0, 3.0) == home_grids(MappingCoreSettings(), 4.0, 3.0)
    assert home_grids(service.core(), 4.0, 3.0) == home_grids(service, 4.0, 3.0)
    assert home_grids(service, 4.0, 3.0) != home_grids(core, 4.0, 3.0)


def test_the_service_settings_are_core_settings_with_the_same_defaults() -> None:
    service, core = assert_service_extends_core(MappingSettings, MappingCoreSettings)
    assert core.semantic is not service.semantic


def test_yaml_keys_of_core_and_node_fields_still_load(tmp_path) -> None:
    path = tmp_path / "mapping.yaml"
    path.write_text("semantic:\n  alpha: 0.7\nlaser_period: 0.2\nmemory:\n  mode: prior\nhome: flat\n")
    s = load_settings(MappingSettings, path)
    assert (s.semantic.alpha, s.laser_period, s.memory.mode, s.home) == (0.7, 0.2, "prior", "flat")


def test_both_refuse_unknown_fields_and_the_core_refuses_the_nodes() -> None:
    with pytest.raises(ValidationError):
        MappingSettings(nonsense=1)
    with pytest.raises(ValidationError):
        MappingCoreSettings(home="flat")
