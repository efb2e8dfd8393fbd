"""A tiny NBV sweep through Hydra's submitit launcher (local executor: real jobs in subprocesses),
a job that dies, resume, and experiments.report on the sweep folder."""

from __future__ import annotations

import os
import subprocess
import sys

import pytest

from tests.helpers import REPO

pytest.importorskip("hydra_plugins.hydra_submitit_launcher")


def _sweep(folder, seeds: str):
    args = [sys.executable, "-m", "experiments.nbv", "-m", "hydra/launcher=local", "+preset=tiny", "device=cpu",
            f"seed={seeds}", "method=[vista,random]", "log.rerun=false", "log.splat=false", f"hydra.sweep.dir={folder}"]
    env = dict(os.environ, HF_HUB_OFFLINE="1", TRANSFORMERS_OFFLINE="1", OMP_NUM_THREADS="1")
    return subprocess.run(args, capture_output=True, text=True, cwd=REPO, env=env, timeout=600)


def test_submitit_local_sweep_resumes_and_reports(tmp_path):
    sweep = tmp_path / "sweep"
    done = _sweep(sweep, "0,1,-1")
    # The job with a bad seed dies with a clear error; the others' results are intact.
    assert done.returncode != 0 and "seed: expected an integer >= 0, got -1" in done.stderr
    results = {p.parent.name: p for p in sweep.rglob("results.json")}
    assert sorted(results) == ["seed0", "seed1"]
    lines = (sweep / "jobs.txt").read_text().splitlines()
    assert sorted(line.split()[3].rstrip(":") for line in lines) == ["COMPLETED", "COMPLETED", "FAILED"]
    assert list((sweep / ".submitit").iterdir())  # submitit's per-job logs live beside the results
    stamps = {name: path.stat().st_mtime_ns for name, path in results.items()}
    again = _sweep(sweep, "0")
    assert again.returncode == 0, again.stderr[-2000:]
    assert results["seed0"].stat().st_mtime_ns == stamps["seed0"]  # a finished trial is not rerun
    report = subprocess.run([sys.executable, "-m", "experiments.report", str(sweep)], capture_output=True, text=True, cwd=REPO)
    assert report.returncode == 0, report.stderr
    assert "| sim_default_0 | vista | 2 |" in report.stdout and "| sim_default_0 | random | 2 " in report.stdout
    assert "| sim_default_0 | random | 2 | " in report.stdout.split("Paired differences")[1]  # vista vs random, 2 seeds


def test_slurm_preset_composes_with_its_defaults():
    from vista.study.configs import compose

    launcher = compose("nbv", ["hydra/launcher=slurm", "hydra.launcher.partition=gpu"]).hydra.launcher
    assert launcher._target_.endswith("SlurmLauncher") and launcher.partition == "gpu"
    assert (launcher.gpus_per_task, launcher.timeout_min, launcher.array_parallelism) == (1, 240, 32)
    assert launcher.submitit_folder == "outputs/nbv/sweep/.submitit/%j"  # beside the results
