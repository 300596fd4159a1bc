"""The project's imports run one way (DESIGN §12), and the scanner that checks it catches each violation."""

from __future__ import annotations

from pathlib import Path

import pytest

from support.layers import scan, violations

ROOT = Path(__file__).resolve().parents[3]


def _tree(tmp_path: Path, files: dict[str, str]) -> Path:
    for name, text in {"world/__init__.py": "", "bus/__init__.py": "", "services/__init__.py": "",
                       "services/a/__init__.py": "", "services/b/__init__.py": "", "iqa/__init__.py": "",
                       **files}.items():
        path = tmp_path / name
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(text)
    return tmp_path


def _rules(tmp_path: Path, files: dict[str, str]) -> set[str]:
    return {v.rule for v in violations(scan(_tree(tmp_path, files)))}


def test_the_project_imports_run_one_way() -> None:
    found = violations(scan(ROOT))
    assert not found, "\n".join(map(str, found))


def test_the_scan_sees_the_project() -> None:
    imports = scan(ROOT)
    assert any(i.source == "services.planner.layout" and i.target == "services.manipulation.door_approach"
               for i in imports)
    assert any(i.source.startswith("world.") for i in imports)


def test_a_clean_tree_passes(tmp_path: Path) -> None:
    assert _rules(tmp_path, {"world/scene.py": "import numpy\n",
                             "bus/node.py": "from world.scene import x\nimport zenoh\n",
                             "services/a/core.py": "from bus.node import y\nfrom world import scene\n",
                             "services/b/core.py": "from services.a.core import z\n",
                             "iqa/cli.py": "def main():\n    from services.b.core import z\n"}) == set()


@pytest.mark.parametrize(("files", "rule"), [
    ({"services/a/core.py": "from iqa.cli import main\n", "iqa/cli.py": ""}, "upward import"),
    ({"world/scene.py": "def f():\n    from iqa import cli\n", "iqa/cli.py": ""}, "upward import"),
    ({"bus/node.py": "from services.a.core import x\n", "services/a/core.py": ""}, "upward import"),
    ({"world/scene.py": "from bus.node import x\n", "bus/node.py": ""}, "upward import"),
    ({"world/scene.py": "import dartpy as dart\n"}, "world imports a runtime"),
    ({"world/scene.py": "import zenoh\n"}, "world imports a runtime"),
    ({"world/scene.py": "from torch import nn\n"}, "world imports a runtime"),
    ({"services/a/core.py": "from services.b.core import x\n", "services/b/core.py": "from services.a import core\n"},
     "import cycle"),
    ({"services/a/x.py": "from .y import f\n", "services/a/y.py": "from . import x\n"}, "import cycle"),
    ({"services/a/core.py": "from services.b.core import x\n",
      "services/b/core.py": "def f():\n    from services.a.core import y\n"}, "import in a function dodging a cycle"),
])
def test_each_violation_is_caught(tmp_path: Path, files: dict[str, str], rule: str) -> None:
    assert rule in _rules(tmp_path, files)


def test_a_lazy_import_without_a_cycle_is_allowed(tmp_path: Path) -> None:
    assert _rules(tmp_path, {"services/a/core.py": "def f():\n    from services.b.heavy import net\n",
                             "services/b/heavy.py": "import torch\n"}) == set()
