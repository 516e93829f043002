"""The env package's layers point one way: ``config`` (a leaf) <- ``core`` <- ``traffic`` backends <- gymnasium envs.

Checked statically over every import statement of ``envs/`` (function-level ones included) and dynamically (importing
the core loads no traffic backend). Also: the SUMO side never imports the numpy IDM backend, and function-level imports
are reserved for the optional/heavy modules, each with a comment saying why.
"""

from __future__ import annotations

import ast
import subprocess
import sys
from pathlib import Path

import pytest

ENVS = Path(__file__).resolve().parent.parent / "envs"
LAZY_OK = {"pygame", "libsumo", "traci", "sumo"}
"""Modules that may be imported inside a function (optional at run time or heavy, and only some code paths need them)."""


def module_name(path: Path) -> str:
    """``edsac_envs.<...>`` name of a file under ``envs/``."""
    parts = path.relative_to(ENVS).with_suffix("").parts
    return ".".join(("edsac_envs", *(parts[:-1] if parts[-1] == "__init__" else parts)))


def imports(path: Path) -> list[tuple[str, bool, int]]:
    """``(absolute module, at function level, line)`` of every import in ``path`` (relative ones resolved)."""
    tree = ast.parse(path.read_text(), filename=str(path))
    package = module_name(path) if path.name == "__init__.py" else module_name(path).rsplit(".", 1)[0]
    nested: set[int] = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef):
            nested.update(id(n) for n in ast.walk(node) if n is not node)
    out: list[tuple[str, bool, int]] = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            out.extend((alias.name, id(node) in nested, node.lineno) for alias in node.names)
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")[: len(package.split(".")) - node.level + 1]
                name = ".".join([*base, node.module] if node.module else base)
            else:
                name = str(node.module)
            out.append((name, id(node) in nested, node.lineno))
    return out


def files(under: str = "") -> list[Path]:
    return sorted((ENVS / under).rglob("*.py"))


def first_party(names: list[tuple[str, bool, int]]) -> set[str]:
    return {n for n, _, _ in names if n == "edsac_envs" or n.startswith("edsac_envs.")}


def test_scanner_sees_relative_and_function_level_imports() -> None:
    sumo = first_party(imports(ENVS / "traffic" / "sumo.py"))
    assert {"edsac_envs.core.road", "edsac_envs.traffic.placement"} <= sumo  # absolute and ``from .placement``
    assert ("libsumo", True) in {(n, lazy) for n, lazy, _ in imports(ENVS / "traffic" / "sumo_session.py")}


@pytest.mark.parametrize("path", files("core"), ids=lambda p: p.name)
def test_core_imports_only_the_core_and_config(path: Path) -> None:
    bad = {n for n in first_party(imports(path)) if not n.startswith(("edsac_envs.core", "edsac_envs.config"))}
    assert not bad, f"{path.name} imports {sorted(bad)}"


@pytest.mark.parametrize("path", files("traffic"), ids=lambda p: p.name)
def test_traffic_imports_only_core_config_and_traffic(path: Path) -> None:
    allowed = ("edsac_envs.core", "edsac_envs.config", "edsac_envs.traffic")
    bad = {n for n in first_party(imports(path)) if not n.startswith(allowed)}
    assert not bad, f"{path.name} imports {sorted(bad)}"


@pytest.mark.parametrize("path", [p for p in files() if p.name.startswith("sumo")], ids=lambda p: str(p.relative_to(ENVS)))
def test_the_sumo_side_never_imports_the_idm_backend(path: Path) -> None:
    assert "edsac_envs.traffic.idm_mobil" not in first_party(imports(path))


@pytest.mark.parametrize("path", files(), ids=lambda p: str(p.relative_to(ENVS)))
def test_function_level_imports_are_optional_modules_with_a_reason(path: Path) -> None:
    lines = path.read_text().splitlines()
    for name, lazy, line in imports(path):
        if not lazy:
            continue
        assert name.split(".")[0] in LAZY_OK, f"{path.name}:{line} imports {name} inside a function"
        context = lines[max(line - 3, 0) : line]  # the import's line and the two above it
        assert any("#" in text for text in context), f"{path.name}:{line}: say why {name} is imported lazily"


def test_importing_the_core_loads_no_backend_or_env() -> None:
    code = (
        "import sys, edsac_envs.core, edsac_envs.core.task; "
        "bad = [m for m in sys.modules if m.startswith(('edsac_envs.traffic', 'edsac_envs.highway_env', "
        "'edsac_envs.sumo_env', 'edsac_envs.drivers', 'sb3_edsac'))]; assert not bad, bad"
    )
    subprocess.run([sys.executable, "-c", code], check=True)
