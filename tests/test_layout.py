"""The tree is the architecture (docs/ARCHITECTURE.md): who may import whom.

The core (``companion/*.py`` but the session, with ``fdd/`` and ``planning/``) is pure: no
I/O rooms. ``link/`` (the MAVLink shell) and ``log/`` (the record) sit on the core;
``session`` drives core, link and log together; ``flights/`` runs whole flights as
processes (one, or a campaign); ``cli/`` sits on top. ``companion`` and
``sitl`` never import each other, and the benches use public names only.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


def _room(module: str) -> str:
    parts = module.split(".")
    if parts[0] != "companion":
        return parts[0]
    if len(parts) > 1 and parts[1] in ("link", "log", "cli", "session", "flights"):
        return parts[1]
    if len(parts) > 1 and parts[1] == "searches":  # the session's worker beside the loop
        return "session"
    return "core"  # the algorithm, fdd/ and planning/


# room -> rooms it must not import
FORBIDDEN = {
    "core": {"link", "log", "cli", "session", "sitl", "flights"},
    "link": {"log", "cli", "session", "sitl", "flights"},
    "log": {"cli", "session", "sitl", "flights"},
    "session": {"cli", "sitl", "flights"},
    "flights": {"cli", "sitl"},
    "cli": {"sitl"},
    "sitl": {"core", "link", "log", "cli", "session", "flights"},
}


def _imports(path: Path) -> list[tuple[str, list[str]]]:
    """(module, names) for every absolute import in a file."""
    out = []
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        if isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            out.append((node.module, [a.name for a in node.names]))
        elif isinstance(node, ast.Import):
            out.extend((a.name, []) for a in node.names)
    return out


def _module_name(path: Path) -> str:
    rel = path.relative_to(ROOT).with_suffix("")
    return ".".join(rel.parts[:-1] if rel.name == "__init__" else rel.parts)


SOURCES = sorted([*(ROOT / "companion").rglob("*.py"), *(ROOT / "sitl").rglob("*.py")])


@pytest.mark.parametrize("path", SOURCES, ids=lambda p: str(p.relative_to(ROOT)))
def test_each_room_imports_only_what_lies_beneath_it(path: Path) -> None:
    room = _room(_module_name(path))
    for module, names in _imports(path):
        targets = [module] if module != "companion" else [f"companion.{n}" for n in names]
        for target in targets:
            if target.split(".")[0] not in ("companion", "sitl"):
                continue
            assert _room(target) not in FORBIDDEN[room], f"{room} imports {target}"


def test_the_rooms_are_the_ones_the_architecture_names() -> None:
    rooms = {p.name for p in (ROOT / "companion").iterdir() if (p / "__init__.py").exists()}
    assert rooms == {"cli", "fdd", "flights", "link", "log", "planning"}
    rooms = {_room(_module_name(p)) for p in SOURCES}
    assert rooms == set(FORBIDDEN)


@pytest.mark.parametrize("path", sorted((ROOT / "bench").glob("*.py")), ids=lambda p: p.name)
def test_the_benches_use_public_names(path: Path) -> None:
    for module, names in _imports(path):
        if module.split(".")[0] in ("companion", "sitl"):
            assert not any(n.startswith("_") for n in names), f"{module}: {names}"
            assert not any(part.startswith("_") for part in module.split("."))
