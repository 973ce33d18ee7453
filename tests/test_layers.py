"""The import-linter contract of pyproject.toml: layers only point down (cli > bench > scenarios >
the independent chapter packages > optim > robot > environment | io > errors).

Runs `lint-imports` (import-linter's command; its Python API has no stable check function) on
the package, and on a copy with one upward import to show the check can fail.
"""

import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

pytest.importorskip("importlinter")

ROOT = Path(__file__).resolve().parents[1]


def _lint_imports(cwd: Path, pythonpath: Path | None = None) -> subprocess.CompletedProcess:
    script = Path(sys.executable).with_name("lint-imports")
    command = [str(script)] if script.is_file() else [
        sys.executable, "-c", "from importlinter.cli import lint_imports_command as c; c()"]
    env = None if pythonpath is None else {**os.environ, "PYTHONPATH": str(pythonpath)}
    return subprocess.run([*command, "--no-cache", "--no-logo"], cwd=cwd, env=env,
                          capture_output=True, text=True, timeout=300)


def test_the_layers_contract_is_kept():
    r = _lint_imports(ROOT)
    if r.returncode != 0:
        pytest.fail(f"lint-imports failed (exit {r.returncode}):\n{r.stdout}\n{r.stderr}",
                    pytrace=False)
    assert "1 kept, 0 broken" in r.stdout


def test_an_upward_import_breaks_the_contract(tmp_path):
    shutil.copytree(ROOT / "hoap_drake", tmp_path / "hoap_drake",
                    ignore=shutil.ignore_patterns("__pycache__"))
    shutil.copy(ROOT / "pyproject.toml", tmp_path)
    com_path = tmp_path / "hoap_drake" / "planning" / "com_path.py"
    com_path.write_text(com_path.read_text() + "\nfrom hoap_drake.perception import plots  # noqa\n")
    r = _lint_imports(tmp_path, pythonpath=tmp_path)
    assert r.returncode == 1, r.stdout + r.stderr
    assert "BROKEN" in r.stdout and "0 kept, 1 broken" in r.stdout
    assert "hoap_drake.planning.com_path -> hoap_drake.perception.plots" in r.stdout
