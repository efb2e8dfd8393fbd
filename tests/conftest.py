"""Shared pytest setup: the offline environment, and the fixtures several test files use."""

import os
import pathlib

import pytest

# Offline: the text model ships in a package; nothing may be fetched from a hub.
os.environ.setdefault("HF_HUB_OFFLINE", "1")
os.environ.setdefault("TRANSFORMERS_OFFLINE", "1")
os.environ.setdefault("WARP_CACHE_PATH", str(pathlib.Path(__file__).resolve().parents[1] / ".warp-cache"))


@pytest.fixture(scope="module")
def room_map():
    """The planner tests' synthetic room (`room` of tests/plan_helpers.py) on the CPU, once per module."""
    from tests.plan_helpers import room

    return room()
