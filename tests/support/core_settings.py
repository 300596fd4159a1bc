"""The shared check that a service's settings are its core's settings plus the env and the node's fields."""

from __future__ import annotations

from pydantic import BaseModel
from pydantic_settings import BaseSettings


def assert_service_extends_core(service_type: type[BaseSettings],
                                core_type: type[BaseModel]) -> tuple[BaseSettings, BaseModel]:
    """The service settings inherit the core settings, add fields, and hand the core an equal plain copy
    (the service settings and that copy, for checks of their own)."""
    service = service_type()
    assert isinstance(service, core_type)
    assert not isinstance(core_type(), BaseSettings)
    assert set(core_type.model_fields) < set(service_type.model_fields)
    core = service.core()
    assert type(core) is core_type
    assert core == core_type()
    assert core.model_dump() == service.model_dump(include=set(core_type.model_fields))
    return service, core
