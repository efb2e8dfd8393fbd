"""Rerun logging: the one place that knows entity paths and blueprints."""

from vista.viz import entities
from vista.viz.readback import read_blueprint_views, read_recording
from vista.viz.recorder import Recorder, label_color

__all__ = ["Recorder", "entities", "label_color", "read_blueprint_views", "read_recording"]
