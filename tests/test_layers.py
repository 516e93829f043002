"""The package layers point one way: harness -> plugin, envs never import the plugin, the plugin never imports the envs.

Checked statically over every import statement (function-level ones included), so a lazy import that would only
fail on one code path is caught too, and dynamically (importing the plugin loads neither the harness nor the envs).
"""

from __future__ import annotations

import ast
import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parent.parent
PLUGIN = REPO / "sb3_edsac"
HARNESS = PLUGIN / "harness"
ENVS = REPO / "envs"
# `python -m sb3_edsac` is the console script's alias: an entry point, not a module of the plugin.
ENTRY_POINTS = {PLUGIN / "__main__.py"}


def package_of(path: Path, root: Path = REPO) -> str:
    return ".".join(path.relative_to(root).with_suffix("").parts[:-1])


def imported_modules(path: Path, package: str) -> set[str]:
    """Absolute names of every module ``path`` imports (relative imports resolved against ``package``)."""
    tree = ast.parse(path.read_text(), filename=str(path))
    names: set[str] = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            names.update(alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")[: len(package.split(".")) - node.level + 1]
                names.add(".".join([*base, node.module] if node.module else base))
            else:
                names.add(str(node.module))
    return names


def offending_in(imports: dict[Path, set[str]], forbidden: tuple[str, ...]) -> dict[str, list[str]]:
    """The files whose imports include a forbidden module or one of its submodules."""
    bad = {}
    for path, names in imports.items():
        hits = sorted(m for m in names if any(m == f or m.startswith(f + ".") for f in forbidden))
        if hits:
            bad[str(path)] = hits
    return bad


def offending(files: list[Path], forbidden: tuple[str, ...]) -> dict[str, list[str]]:
    return offending_in({p.relative_to(REPO): imported_modules(p, package_of(p)) for p in files}, forbidden)


def plugin_files() -> list[Path]:
    return [p for p in PLUGIN.rglob("*.py") if HARNESS not in p.parents and p not in ENTRY_POINTS]


def test_import_scanner_sees_function_level_and_relative_imports(tmp_path: Path) -> None:
    probe = tmp_path / "sb3_edsac" / "encoders" / "probe.py"
    probe.parent.mkdir(parents=True)
    probe.write_text("def f():\n    from ..harness import grid\n    import edsac_envs.core\n    from . import esc\n")
    found = imported_modules(probe, package_of(probe, tmp_path))
    assert {"sb3_edsac.harness", "edsac_envs.core", "sb3_edsac.encoders"} <= found
    assert offending_in({probe: found}, ("sb3_edsac.harness",)) == {str(probe): ["sb3_edsac.harness"]}


def test_plugin_imports_neither_harness_nor_envs() -> None:
    assert plugin_files(), "no plugin files found"
    assert offending(plugin_files(), ("sb3_edsac.harness", "edsac_envs", "envs")) == {}


def test_envs_never_import_the_plugin() -> None:
    assert offending(list(ENVS.rglob("*.py")), ("sb3_edsac",)) == {}


@pytest.mark.parametrize(
    "module",
    ["sb3_edsac", "sb3_edsac.dsac", "sb3_edsac.edsac", "sb3_edsac.presets", "sb3_edsac.wrappers", "sb3_edsac.callbacks"],
)
def test_importing_the_plugin_loads_no_harness_or_env(module: str) -> None:
    code = (
        f"import sys, {module}; bad = [m for m in sys.modules if m.startswith(('sb3_edsac.harness', 'edsac_envs', "
        "'rl_zoo3', 'highway_env', 'libsumo'))]; assert not bad, bad"
    )
    subprocess.run([sys.executable, "-c", code], check=True)


def env_files(folder: str, pattern: str = "*.py") -> list[Path]:
    return sorted((ENVS / folder).glob(pattern))


def env_imports(files: list[Path]) -> dict[Path, set[str]]:
    """Imports of files under envs/, named as the installed package ``edsac_envs`` (envs/ is its folder)."""
    return {
        p.relative_to(REPO): {
            m.replace("envs.", "edsac_envs.", 1) if m.startswith("envs.") else m for m in imported_modules(p, package_of(p))
        }
        for p in files
    }


def test_env_core_never_imports_the_backends_or_the_envs() -> None:
    forbidden = ("edsac_envs.traffic", "edsac_envs.highway_env", "edsac_envs.sumo_env", "edsac_envs.drivers")
    assert offending_in(env_imports(env_files("core")), forbidden) == {}


def test_sumo_backend_never_imports_the_numpy_backend() -> None:
    files = [*env_files("traffic", "sumo*.py"), ENVS / "sumo_env.py", ENVS / "sumo_driver.py"]
    assert offending_in(env_imports(files), ("edsac_envs.traffic.idm_mobil",)) == {}
