"""The layer contract in pyproject.toml holds, and it would catch a violation.

Layers, top to bottom: cli > evaluation > learning > flyability > sim > systems > core, and
core imports no Drake. Imports inside functions count (grimp reads every import statement).
"""

import shutil
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent


def lint_imports(root: Path) -> subprocess.CompletedProcess:
    """Run import-linter on the package under ``root`` with ``root``'s pyproject.toml."""
    code = "import sys; from importlinter.cli import lint_imports_command; sys.argv = ['lint-imports']; lint_imports_command()"
    env_path = str(root)
    return subprocess.run(
        [sys.executable, "-c", code], cwd=root, capture_output=True, text=True, timeout=300,
        env={"PYTHONPATH": env_path, "PATH": "/usr/bin:/bin", "HOME": str(root)},
    )


def test_layer_contract_is_kept():
    proc = lint_imports(ROOT)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert "0 broken" in proc.stdout


@pytest.fixture()
def package_copy(tmp_path):
    shutil.copytree(ROOT / "drake_ca", tmp_path / "drake_ca", ignore=shutil.ignore_patterns("__pycache__"))
    shutil.copy(ROOT / "pyproject.toml", tmp_path / "pyproject.toml")
    return tmp_path


@pytest.mark.parametrize(
    ("module", "line", "contract"),
    [
        # An upward import hidden in a function body: core reaching into the CLI.
        ("core/errors.py", "def _leak():\n    from drake_ca.cli import main  # noqa\n", "Layers"),
        # A sideways-up import between layers: systems reaching into sim.
        ("systems/plant.py", "import drake_ca.sim.simulation  # noqa\n", "Layers"),
        # Drake in the pure core.
        ("core/encounter.py", "import pydrake.systems.framework  # noqa\n", "core is numpy"),
    ],
)
def test_contract_catches_a_forbidden_import(package_copy, module, line, contract):
    path = package_copy / "drake_ca" / module
    path.write_text(path.read_text() + "\n" + line)
    proc = lint_imports(package_copy)
    assert proc.returncode != 0
    assert f"{contract}" in proc.stdout and "BROKEN" in proc.stdout
