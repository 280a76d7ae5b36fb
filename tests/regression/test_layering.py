"""The layers of the distribution, and the generic names of its top-level packages.

Layers, bottom up: the core ``wcmps`` (scene, solver, output), ``dem_reference``, ``validation``,
and the application shell ``wcmps.cli`` (with ``wcmps.__main__``, the entry point) above all
three. The core imports nothing above itself: not when its modules are imported (a fresh
interpreter's sys.modules), and not inside a function either (every import statement of its
sources). ``validation`` and ``dem_reference`` are generic names, so the command line refuses,
with one line and exit status 2, to run with another project's package of either name.
"""

from __future__ import annotations

import ast
import json
import os
import pkgutil
import subprocess
import sys
from pathlib import Path

import pytest

import wcmps
from wcmps import cli

REPOSITORY = Path(wcmps.__file__).resolve().parents[1]
SHELL = {"wcmps.cli", "wcmps.__main__"}
LAYERS_ABOVE_THE_CORE = ("validation", "dem_reference")

# Upward imports of the core that are known and not yet removed, as (module, imported module):
# none since the [dem] table's schema moved into the core with the scene's (wcmps.dem_options).
KNOWN_UPWARD_IMPORTS: set[tuple[str, str]] = set()

WALK_AND_IMPORT = r"""
import importlib, json, pkgutil, sys
import wcmps
shell = set(sys.argv[1:])
names = sorted(m.name for m in pkgutil.walk_packages(wcmps.__path__, "wcmps."))
def loaded():
    return sorted(n for n in sys.modules if n.split(".")[0] in ("validation", "dem_reference") or n in shell)
for name in names:
    if name not in shell:
        importlib.import_module(name)
after_core = loaded()
for name in sorted(shell):
    importlib.import_module(name)
print(json.dumps({"modules": names, "after_core": after_core, "after_shell": loaded()}))
"""


def test_importing_every_module_of_the_core_loads_no_layer_above_it():
    environment = {**os.environ, "PYTHONPATH": str(REPOSITORY), "NUMBA_NUM_THREADS": "1"}
    process = subprocess.run([sys.executable, "-c", WALK_AND_IMPORT, *sorted(SHELL)], capture_output=True,
                             text=True, env=environment, cwd=REPOSITORY, timeout=300)
    assert process.returncode == 0, process.stderr
    found = json.loads(process.stdout.strip().splitlines()[-1])
    assert {"wcmps.solver", "wcmps.scene", "wcmps.simulate"} | SHELL <= set(found["modules"])
    assert found["after_core"] == []  # no dem_reference, no validation, and not the shell either
    # the shell imports the layers only when a command runs (``wcmps --version`` loads none)
    assert found["after_shell"] == sorted(SHELL)


def is_our_module(name: str) -> bool:
    """Whether the dotted ``name`` is a module or package of this repository."""
    path = REPOSITORY.joinpath(*name.split("."))
    return path.with_suffix(".py").is_file() or (path / "__init__.py").is_file()


def imported_modules(source: Path, module: str) -> set[str]:
    """Every module an import statement of ``source`` names, at any depth (function bodies
    included), relative imports resolved against ``module``'s package; ``from P import name``
    names P, and P.name too where that is a module of ours (``from . import cli``)."""
    package = module if source.name == "__init__.py" else module.rpartition(".")[0]
    names = set()
    for node in ast.walk(ast.parse(source.read_text(), str(source))):
        if isinstance(node, ast.Import):
            names.update(alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom):
            base = package.split(".")
            base = base[:len(base) - node.level + 1] if node.level else []
            target = ".".join(base + ([node.module] if node.module else []))
            names.add(target)
            names.update(f"{target}.{alias.name}" for alias in node.names if is_our_module(f"{target}.{alias.name}"))
    return names


def core_sources() -> dict[str, Path]:
    sources = {}
    for info in pkgutil.walk_packages(wcmps.__path__, "wcmps."):
        spec = info.module_finder.find_spec(info.name.rpartition(".")[2])
        sources[info.name] = Path(spec.origin)
    return sources


def test_no_module_of_the_core_imports_a_layer_above_it_even_inside_a_function():
    upward = set()
    for module, source in core_sources().items():
        if module in SHELL:
            continue
        for name in imported_modules(source, module):
            if name.split(".")[0] in LAYERS_ABOVE_THE_CORE or name in SHELL:
                upward.add((module, name))
    assert upward == KNOWN_UPWARD_IMPORTS


def test_the_scan_sees_the_shells_own_imports_of_the_layers():
    """The scan of the test above finds imports inside functions: the shell's are all there."""
    names = imported_modules(core_sources()["wcmps.cli"], "wcmps.cli")
    assert {"validation.campaign", "validation.dam_break", "dem_reference.pipeline", "wcmps.errors"} <= names
    assert "wcmps.cli" in imported_modules(core_sources()["wcmps.__main__"], "wcmps.__main__")


def test_our_packages_carry_their_marker():
    for name in cli.OWN_PACKAGES:
        assert cli.foreign_package(name) is None


@pytest.mark.parametrize("name", ["validation", "dem_reference"])
@pytest.mark.parametrize("command", [["run", "{scene}", "--out", "{out}"], ["dem", "{scene}", "--out", "{out}",
                                                                             "--dry-run"]])
def test_another_projects_package_of_the_same_name_stops_the_command_line(tmp_path, name, command):
    """A ``validation`` (or ``dem_reference``) of another distribution earlier on the path: one
    line naming it and the fix, exit status 2, nothing written."""
    foreign = tmp_path / "site" / name
    foreign.mkdir(parents=True)
    (foreign / "__init__.py").write_text('"""An unrelated project that happens to use the name."""\n')
    scene = REPOSITORY / "validation" / "cases" / "silo" / "scene.toml"
    out = tmp_path / "out"
    arguments = [part.format(scene=scene, out=out) for part in command]
    environment = {**os.environ, "PYTHONPATH": os.pathsep.join([str(tmp_path / "site"), str(REPOSITORY)]),
                   "NUMBA_NUM_THREADS": "1"}
    process = subprocess.run([sys.executable, "-m", "wcmps", *arguments], capture_output=True, text=True,
                             env=environment, cwd=tmp_path, timeout=300)
    assert process.returncode == 2
    assert process.stderr.strip().splitlines() == [
        f"wcmps: error: the package {name!r} imported from {foreign} is not wcmps's (another distribution "
        "installs the same name); install wcmps in its own virtual environment"]
    assert not out.exists()


def test_version_answers_before_the_packages_are_checked(tmp_path):
    """``wcmps --version`` works whatever else is installed (it reads only the core)."""
    foreign = tmp_path / "site" / "validation"
    foreign.mkdir(parents=True)
    (foreign / "__init__.py").write_text("")
    environment = {**os.environ, "PYTHONPATH": os.pathsep.join([str(tmp_path / "site"), str(REPOSITORY)])}
    process = subprocess.run([sys.executable, "-m", "wcmps", "--version"], capture_output=True, text=True,
                             env=environment, cwd=tmp_path, timeout=300)
    assert (process.returncode, process.stdout.strip()) == (0, f"wcmps {wcmps.__version__}")
