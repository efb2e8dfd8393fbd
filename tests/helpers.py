"""Shared test helpers: per-device parametrisation and the shared data folder."""

from __future__ import annotations

import pathlib

import pytest

from vista import device as vista_device

REPO = pathlib.Path(__file__).resolve().parents[1]
SHARED_DATA = REPO.parent / "shared" / "data"

# Use as @all_devices on a test taking a `device` argument: runs on "cpu" always and on
# "cuda:0" when Warp sees a GPU (test ids test_x[cpu], test_x[cuda:0]).
all_devices = pytest.mark.parametrize("device", vista_device.available())


def shared_data(name: str) -> pathlib.Path:
    """Path of ../shared/data/<name>, skipping the test with a reason when it is absent."""
    path = SHARED_DATA / name
    if not path.exists():
        pytest.skip(f"reference data {path} is absent (see ../shared/data/README.md)")
    return path
