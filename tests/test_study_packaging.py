"""A non-editable install runs the study from any folder: the configs ship inside the wheel.

The fresh venv borrows this interpreter's installed dependencies (a .pth line naming its
site-packages; .pth files there are not processed, so an editable install of the project there
stays out of the way) and gets the project itself from a wheel built from a copy of the sources,
with `pip install --no-deps --ignore-installed`: offline, about half a minute, and the running
environment is never touched.
"""

from __future__ import annotations

import json
import os
import shutil
import site
import subprocess
import sys

import pytest

from tests.helpers import REPO

SOURCES = ("pyproject.toml", "setup.py", "README.md", "vista", "vista_kernels", "experiments", "configs")


def _run(args, **kwargs):
    done = subprocess.run(args, capture_output=True, text=True, timeout=300, **kwargs)
    assert done.returncode == 0, f"{args}\n{done.stdout[-3000:]}\n{done.stderr[-3000:]}"
    return done


def test_non_editable_install_runs_the_tiny_study_from_another_folder(tmp_path):
    pytest.importorskip("setuptools")
    src = tmp_path / "src"
    src.mkdir()
    for name in SOURCES:
        origin = REPO / name
        if origin.is_dir():
            shutil.copytree(origin, src / name, ignore=shutil.ignore_patterns("__pycache__", "*.pyc"))
        else:
            shutil.copy2(origin, src / name)
    _run([sys.executable, "-m", "pip", "wheel", "-q", "--no-deps", "--no-build-isolation", "--no-index", str(src), "-w", str(tmp_path / "dist")])
    (wheel,) = (tmp_path / "dist").glob("vista-*.whl")
    venv = tmp_path / "venv"
    _run([sys.executable, "-m", "venv", "--without-pip", str(venv)])
    python = venv / "bin" / "python"
    inner = _run([str(python), "-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])"]).stdout.strip()
    with open(os.path.join(inner, "borrowed_dependencies.pth"), "w") as handle:
        handle.write("\n".join(site.getsitepackages()) + "\n")
    _run([str(python), "-m", "pip", "install", "-q", "--no-deps", "--ignore-installed", "--no-index", str(wheel)])
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    env = dict(os.environ, PYTHONPATH="", HF_HUB_OFFLINE="1", TRANSFORMERS_OFFLINE="1")
    where = _run([str(python), "-c", "import experiments, vista_configs, vista.study.configs as c; print(experiments.__file__); print(c.config_dir())"],
                 cwd=elsewhere, env=env).stdout.split()
    assert all(path.startswith(inner) for path in where), where
    _run([str(python), "-m", "experiments.nbv", "+preset=tiny", "device=cpu", "method=[vista,random]", "log.rerun=false"],
         cwd=elsewhere, env=env)
    (results,) = (elsewhere / "outputs" / "nbv").rglob("results.json")
    data = json.loads(results.read_text())
    assert data["complete"] and [t["method"] for t in data["trials"]] == ["vista", "random"]
    assert data["code"]["commit"] is None and data["code"]["version"] == "0.1.0"  # an install is no checkout
    assert (results.parent / "splat_vista.ply").is_file()
