"""`schemas/` is also the ROS 2 interface package `iqa_msgs`: its package.xml and CMakeLists.txt stay in step
with the .msg/.srv files and the registry, and the package alone gives the types the stack uses."""

from __future__ import annotations

import re
import shutil
import tomllib
import xml.etree.ElementTree as ET
from pathlib import Path

from schemas import registry
from schemas.types import PACKAGE, SCHEMA_DIR, build_typestore, own_definitions, typestore

ROOT = SCHEMA_DIR.parent


def _interface_files() -> list[str]:
    return sorted(f"{kind}/{p.name}" for kind in ("msg", "srv") for p in (SCHEMA_DIR / kind).glob(f"*.{kind}"))


def _referenced_packages() -> set[str]:
    """The packages whose types the interface files use (besides their own)."""
    used = set()
    for name in _interface_files():
        for line in (SCHEMA_DIR / name).read_text().splitlines():
            if m := re.match(r"\s*([a-z_][a-z0-9_]*)/[A-Z]\w*", line):
                used.add(m.group(1))
    return used


def test_the_build_files_list_every_interface_and_dependency() -> None:
    cmake = (SCHEMA_DIR / "CMakeLists.txt").read_text()
    assert re.search(r"project\((\w+)\)", cmake).group(1) == PACKAGE
    listed = re.search(r"rosidl_generate_interfaces\(\$\{PROJECT_NAME\}(.*?)DEPENDENCIES([^)]*)\)", cmake, re.S)
    assert sorted(re.findall(r'"([^"]+)"', listed.group(1))) == _interface_files()
    deps = set(listed.group(2).split())
    assert deps == _referenced_packages()
    assert all(f"find_package({d} REQUIRED)" in cmake for d in deps)
    package = ET.parse(SCHEMA_DIR / "package.xml").getroot()
    assert package.get("format") == "3" and package.findtext("name") == PACKAGE
    version = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]["version"]
    assert package.findtext("version") == version
    assert {d.text for d in package.findall("depend")} == deps
    assert package.findtext("member_of_group") == "rosidl_interface_packages"
    assert package.findtext("buildtool_depend") == "ament_cmake"
    assert package.findtext("export/build_type") == "ament_cmake"


def test_every_own_type_of_the_registry_has_its_file() -> None:
    own = {t for t in [*(x.type for x in registry.TOPICS.values()), *(x.type for x in registry.SERVICES.values())]
           if t.startswith(f"{PACKAGE}/")}
    assert {f"{t.split('/')[1]}/{t.split('/')[2]}.{t.split('/')[1]}" for t in own} <= set(_interface_files())


def test_the_package_alone_gives_the_stack_s_types_hash_for_hash(tmp_path: Path) -> None:
    copy = tmp_path / PACKAGE
    copy.mkdir()
    for part in ("package.xml", "CMakeLists.txt", "msg", "srv"):
        (shutil.copytree if (SCHEMA_DIR / part).is_dir() else shutil.copy)(SCHEMA_DIR / part, copy / part)
    parsed = own_definitions(copy)  # rosbags reads the package's own files
    assert parsed.keys() == own_definitions().keys()
    store = build_typestore(parsed)  # Jazzy's types with the copy's definitions in place of the shipped ones
    for name in parsed:
        assert store.hash_rihs01(name) == typestore().hash_rihs01(name), name
