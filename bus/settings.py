"""Settings shared by every process: where the bus is and which robot this is."""

from __future__ import annotations

import logging
from pathlib import Path
from typing import Any, TypeVar

import yaml
from pydantic import Field
from pydantic_settings import BaseSettings, SettingsConfigDict

from schemas.registry import Role

DEFAULT_ENDPOINT = "tcp/127.0.0.1:7447"

log = logging.getLogger(__name__)


class BusSettings(BaseSettings):
    """How a process joins the Zenoh bus (env prefix IQA_BUS_, shared by every process)."""

    model_config = SettingsConfigDict(env_prefix="IQA_BUS_", extra="forbid")

    endpoint: str = Field(DEFAULT_ENDPOINT, description="router endpoint to connect to (or listen on)")
    domain: int = Field(0, ge=0, le=232, description="ROS domain id (first key chunk)")
    robot: str = Field("robot0", pattern=r"^[A-Za-z_][A-Za-z0-9_]*$", description="robot namespace")
    lease_ms: int = Field(10000, ge=500, description="transport lease: a frozen peer is noticed after it (a short "
                          "lease also drops sessions whose process is starved of CPU for that long, and their "
                          "pending queries end unanswered)")
    connect_timeout_s: float = Field(10.0, gt=0, le=600, description="how long a client retries joining the "
                                     "router before giving up (it may start a moment after the client)")
    max_stamp_lead_s: float = Field(5.0, gt=0, description="a sample stamped further ahead of the last /clock is "
                                    "refused (a scan from the future would open every later sim-time barrier)")
    secure_dir: Path | None = Field(None, description="folder made by `iqa secure init`: join over mutual TLS with "
                                    "the role's certificate and password (the router: its certificate, the "
                                    "passwords and the access control)")
    role: Role = Field(Role.ROBOT, description="whose credentials to use from secure_dir (the stack's own "
                       "processes are robot)")
    insecure: bool = Field(False, description="let the router listen beyond loopback in plain TCP, with no "
                           "authentication (warned at every start)")
    lossless_interfaces: tuple[str, ...] = Field(("lo",), description="the router's network interfaces that the "
                                                 "stack's own processes use: lossless samples block there; on every "
                                                 "other interface (remote subscribers) they are dropped under "
                                                 "congestion, so a stalled remote viewer cannot hold the stack")


class ServiceSettings(BaseSettings):
    """Base of each service's settings: env prefix per service, optional YAML file, bus settings."""

    model_config = SettingsConfigDict(env_nested_delimiter="__", extra="forbid")
    bus: BusSettings = Field(default_factory=BusSettings)


S = TypeVar("S", bound=ServiceSettings)


def load_settings(cls: type[S], yaml_path: Path | None = None, **overrides: Any) -> S:
    """Resolve settings: overrides, then a YAML file, then the environment, then defaults."""
    data: dict[str, Any] = {}
    if yaml_path is not None:
        loaded = yaml.safe_load(Path(yaml_path).read_text()) or {}
        if not isinstance(loaded, dict):
            raise ValueError(f"settings file {yaml_path}: top level must be a mapping")
        data.update(loaded)
    data.update(overrides)
    return cls(**data)


def log_settings(settings: BaseSettings) -> None:
    """Log the resolved configuration of a service at start."""
    log.info("settings %s: %s", type(settings).__name__, settings.model_dump_json())


class RouterSettings(ServiceSettings):
    """Settings of the router process (env prefix IQA_ROUTER_); `bus.endpoint` is where it listens."""

    model_config = SettingsConfigDict(env_prefix="IQA_ROUTER_", env_nested_delimiter="__", extra="forbid")
