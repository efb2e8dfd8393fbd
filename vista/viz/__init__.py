"""Rerun logging: the one place that knows entity paths and blueprints."""
