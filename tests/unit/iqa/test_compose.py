"""The stack file is consistent with the registry: every edge exists and its type matches."""

from __future__ import annotations

import importlib.util

import pytest

from bus.settings import BusSettings
from iqa.launch import LaunchError, load_stack, supervisor_config
from schemas import registry


def test_every_process_module_exists() -> None:
    for name, proc in load_stack().processes.items():
        assert importlib.util.find_spec(proc.module) is not None, f"{name}: no module {proc.module}"


def test_every_edge_names_a_registry_entry_with_one_type() -> None:
    stack = load_stack()
    published: dict[str, str] = {}
    served: set[str] = set()
    for proc in stack.processes.values():
        for t in proc.publishes:
            published[t] = registry.topic(t).type
        served |= {registry.service(s).name for s in proc.serves}
    for name, proc in stack.processes.items():
        for t in proc.subscribes:
            assert t in published, f"{name} subscribes to {t}, which no process publishes"
            assert published[t] == registry.topic(t).type
        for s in proc.calls:
            assert s in served, f"{name} calls {s}, which no process serves"


def test_every_service_process_is_in_the_stack() -> None:
    assert set(load_stack().services) == set(registry.SERVICE_PROCESSES)


def test_supervisor_config_restarts_every_process(tmp_path) -> None:
    conf = supervisor_config(load_stack(), BusSettings(endpoint="tcp/127.0.0.1:7999"), tmp_path)
    for name in load_stack().processes:
        assert f"[program:{name}]" in conf
    # a crash restarts; a refused router (exit 2) and a service that cannot start (exit 3) stay down
    assert conf.count("autorestart=unexpected") == len(load_stack().processes)
    assert conf.count("exitcodes=0,2") == 1 and conf.count("exitcodes=0,3") == len(load_stack().services)
    assert 'IQA_BUS_ENDPOINT="tcp/127.0.0.1:7999"' in conf


def test_services_dial_a_wildcard_router_on_loopback_and_get_only_the_secure_folder(tmp_path) -> None:
    secure = tmp_path / "creds"
    conf = supervisor_config(load_stack(), BusSettings(endpoint="tls/0.0.0.0:7999", secure_dir=secure), tmp_path)
    blocks = {b.split("]", 1)[0]: b for b in conf.split("[program:")[1:]}
    assert 'IQA_BUS_ENDPOINT="tls/0.0.0.0:7999"' in blocks["router"]
    for name in load_stack().services:
        assert 'IQA_BUS_ENDPOINT="tls/127.0.0.1:7999"' in blocks[name]
        assert f'IQA_BUS_SECURE_DIR="{secure.resolve()}"' in blocks[name]
    assert "password" not in conf.lower()


def test_bad_stack_file_is_refused(tmp_path) -> None:
    bad = tmp_path / "stack.yaml"
    bad.write_text("format: memorial-iqa/stack\nversion: 1\nprocesses:\n  x: {modul: a}\n")
    with pytest.raises(LaunchError, match="modul"):
        load_stack(bad)


def test_each_service_readme_lists_its_edges() -> None:
    from pathlib import Path

    root = Path(__file__).resolve().parents[3]
    for name, proc in load_stack().processes.items():
        if name == "router":
            continue
        text = (root / "services" / name / "README.md").read_text()
        for edge in (*proc.publishes, *proc.subscribes, *proc.serves, *proc.calls):
            assert f"`{edge}`" in text or f"`{edge}," in text or f", `{edge}`" in text, f"{name} README lacks {edge}"
