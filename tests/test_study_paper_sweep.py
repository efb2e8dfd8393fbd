"""experiments/paper_sweep.sh's job lists (a stand-in `python` records each call): PRESET=paper's jobs
as gpu_session.sh's nbv-start starts them, PRESET=long's filters and GPU round robin, bad input."""

from __future__ import annotations

import os
import subprocess

from tests.helpers import REPO

FAKE_PYTHON = """#!/bin/sh
echo "${CUDA_VISIBLE_DEVICES:-none} $*" >> "$CALLS"
"""


def _sweep(tmp_path, env: dict, *args: str, folders=("lego", "fox")) -> tuple[subprocess.CompletedProcess, list[str]]:
    bin_dir, data = tmp_path / "bin", tmp_path / "data"
    bin_dir.mkdir(exist_ok=True)
    (bin_dir / "python").write_text(FAKE_PYTHON)
    (bin_dir / "python").chmod(0o755)
    data.mkdir(exist_ok=True)
    for scene in folders:
        (data / scene).mkdir(exist_ok=True)
    calls = tmp_path / "calls.txt"
    calls.unlink(missing_ok=True)
    full = {"PATH": f"{bin_dir}:/usr/bin:/bin", "CALLS": str(calls), "DATA": str(data), "JOBS": "1", **env}
    done = subprocess.run(["bash", str(REPO / "experiments" / "paper_sweep.sh"), str(tmp_path / "out"), *args],
                          capture_output=True, text=True, cwd=tmp_path, env=full, timeout=60)
    return done, calls.read_text().splitlines() if calls.exists() else []


def test_paper_preset_runs_the_fifteen_jobs_as_before(tmp_path):
    done, calls = _sweep(tmp_path, {}, "log.rerun=false", "method=[vista,vista-batch]")
    assert done.returncode == 0, done.stderr
    data, out = tmp_path / "data", tmp_path / "out"
    expected = []
    for seed in (0, 1, 2):
        for scene in ("default", "easy", "hard"):
            expected.append(f"sim-{scene}-seed{seed} scene={scene} seed={seed}")
        expected.append(f"lego-seed{seed} dataset=blender dataset.path={data}/lego seed={seed}")
        expected.append(f"fox-seed{seed} dataset=nerfstudio dataset.path={data}/fox seed={seed}")
    jobs = [f"none -m experiments.nbv +preset=paper {' '.join(line.split()[1:])} log.rerun=false method=[vista,vista-batch] "
            f"hydra.run.dir={out}/{line.split()[0]}" for line in expected]
    assert calls[:-1] == jobs and calls[-1] == f"none -m experiments.report dir={out} out={out}"
    assert len((out / "logs" / "jobs.txt").read_text().splitlines()) == 15


def test_long_preset_filters_and_spreads_jobs_over_gpus(tmp_path):
    env = {"PRESET": "long", "SEEDS": "1 2", "SCENES": "sim-hard fox", "METHODS": "vista,vista-batch uniform", "GPUS": "3"}
    done, calls = _sweep(tmp_path, env)
    assert done.returncode == 0, done.stderr
    out, fox = tmp_path / "out", f"dataset=nerfstudio dataset.path={tmp_path / 'data'}/fox"
    jobs = []
    for seed in (1, 2):
        for scene, args in (("sim-hard", "scene=hard"), ("fox", fox)):
            for name, methods in (("vista+vista-batch", "vista,vista-batch"), ("uniform", "uniform")):
                jobs.append(f"-m experiments.nbv +preset=long {args} seed={seed} method=[{methods}] "
                            f"hydra.run.dir={out}/{scene}-seed{seed}-{name}")
    assert calls[:-1] == [f"{index % 3} {job}" for index, job in enumerate(jobs)]


def test_bad_sweep_input_is_refused_before_any_job(tmp_path):
    for env, message in (({"PRESET": "short"}, "PRESET: expected paper or long"),
                         ({"PRESET": "long", "SCENES": "mars"}, "SCENES: unknown scene mars"),
                         ({"PRESET": "long", "METHODS": "vista,toy"}, "METHODS: no method toy"),
                         ({"GPUS": "0"}, "GPUS: expected a number of GPUs >= 1")):
        done, calls = _sweep(tmp_path, env)
        assert done.returncode == 2 and message in done.stderr and calls == [], (env, done.stderr)
    os.rmdir(tmp_path / "data" / "fox")
    done, calls = _sweep(tmp_path, {"PRESET": "long", "SCENES": "sim-default lego"}, folders=("lego",))
    assert done.returncode == 0 and len(calls) == 3 * 5 * 2 + 1  # fox is not needed
    done, _ = _sweep(tmp_path, {}, folders=("lego",))
    assert done.returncode == 2 and "fox does not exist" in done.stderr
