"""Rerun logging: the one place that knows entity paths and blueprints."""

from vista.viz import entities
from vista.viz.readback import read_blueprint_views, read_recording
from vista.viz.plan import log_plan
from vista.viz.recorder import Recorder, label_color

__all__ = ["Recorder", "entities", "label_color", "log_plan", "read_blueprint_views", "read_recording"]
