"""Hydra callbacks of the studies: one status line per finished sweep job.

    hydra:
      callbacks:
        job_status:
          _target_: vista.study.callbacks.JobStatus

In a multirun, every finished job (whatever the launcher: basic, joblib, submitit on this machine
or on SLURM) prints one line and appends it to <sweep dir>/jobs.txt, so a sweep's progress can be
followed from a terminal on any machine that sees the sweep folder (`tail -f`); the per-trial
lines of each job are in its own output (the terminal, or submitit's logs).
"""

from __future__ import annotations

import datetime
import os
import pathlib

from hydra.experimental.callback import Callback


class JobStatus(Callback):
    def on_job_end(self, config, job_return, **kwargs) -> None:
        from hydra.core.hydra_config import HydraConfig
        from hydra.types import RunMode

        hydra_cfg = HydraConfig.get()
        if hydra_cfg.mode != RunMode.MULTIRUN:
            return
        status = getattr(job_return.status, "name", str(job_return.status))
        when = datetime.datetime.now().isoformat(timespec="seconds")
        folder = pathlib.Path(config.hydra.sweep.dir)
        where = os.path.relpath(hydra_cfg.runtime.output_dir, folder.resolve())
        line = f"{when} job {hydra_cfg.job.num} {status}: {' '.join(job_return.overrides or [])} -> {where}"
        if status != "COMPLETED":
            error = getattr(job_return, "_return_value", None)
            line += f" ({type(error).__name__}: {error})"
        print(f"sweep: {line}", flush=True)
        folder.mkdir(parents=True, exist_ok=True)
        # One short append per job: whole lines even with jobs finishing side by side.
        with open(folder / "jobs.txt", "a") as handle:
            handle.write(line + "\n")
            handle.flush()
            os.fsync(handle.fileno())
