"""Pictures of the search: a top-down trajectory per episode, coloured by time as in the paper's
figure (blue at the start, red at the end), and the success rates with their intervals.

    plot_trajectory(scene, record, "trajectory.png")      # record: an episode's results.json record
    plot_trajectories(scene, records, "trajectories.png")  # a run's episodes side by side
    plot_success_rates(rows, "sr.png")                   # rows: vista.study.explore.report summaries
    plot_perception(record, "perception.png")            # the perception trace of one episode

Rendered with matplotlib's object API (no pyplot), so a notebook's backend is left alone.
"""

from __future__ import annotations

import pathlib

import numpy as np

__all__ = ["BLUE_TO_RED", "EVENT_STYLE", "draw_perception", "draw_trajectory", "plot_perception",
           "plot_success_rates", "plot_trajectories", "plot_trajectory"]

BLUE_TO_RED = ("#1f3fff", "#ff1f1f")


def _colormap():
    from matplotlib.colors import LinearSegmentedColormap

    return LinearSegmentedColormap.from_list("blue_to_red", BLUE_TO_RED)


def draw_trajectory(ax, scene, record: dict, *, colorbar: bool = True) -> None:
    """Draw the floor plan (obstacles at the robot's height band), the target instances, the
    robot's path coloured by time and the detections of `record` on a matplotlib Axes."""
    from matplotlib.collections import LineCollection
    from matplotlib.patches import Polygon

    grid = scene.occupancy()
    ny, nx = grid.shape
    x0, y0 = grid.origin
    extent = (x0, x0 + nx * grid.resolution, y0, y0 + ny * grid.resolution)
    blocked = (grid.clearance <= 0).astype(np.float32)
    ax.imshow(blocked, origin="lower", extent=extent, cmap="Greys", vmin=0, vmax=1.6, interpolation="nearest")
    for obj in scene.objects:
        if obj.name != record["target"]:
            continue
        c, s = np.cos(obj.yaw), np.sin(obj.yaw)
        hx, hy = obj.half_extents[:2]
        corners = np.array([[-hx, -hy], [hx, -hy], [hx, hy], [-hx, hy]]) @ np.array([[c, s], [-s, c]])
        ax.add_patch(Polygon(corners + np.asarray(obj.position[:2]), closed=True, facecolor="#2ca02c", alpha=0.6,
                             edgecolor="#145214", label=f"{obj.name} (target)"))
        ax.add_patch(Polygon(corners + np.asarray(obj.position[:2]), closed=True, fill=False, linestyle=":",
                             edgecolor="#2ca02c"))
    traj = record["trajectory"]
    xy = np.stack([traj["x"], traj["y"]], axis=1)
    t = np.asarray(traj["time"])
    if len(xy) > 1:
        segments = np.stack([xy[:-1], xy[1:]], axis=1)
        lines = LineCollection(segments, cmap=_colormap(), linewidths=2.0)
        lines.set_array(0.5 * (t[:-1] + t[1:]))
        lines.set_clim(0.0, max(float(t[-1]), 1e-6))
        ax.add_collection(lines)
        if colorbar:
            ax.figure.colorbar(lines, ax=ax, label="time (s)", fraction=0.046, pad=0.04)
    ax.plot(xy[0, 0], xy[0, 1], "o", color=BLUE_TO_RED[0], ms=7, label="start")
    found = record.get("found")
    if found:  # the detection the robot reported: the one that ended the episode
        f = found["centroid"]
        if found["correct"]:
            ax.plot(f[0], f[1], "*", color="gold", mec="k", ms=14, label="confirmed detection")
        else:
            ax.plot(f[0], f[1], "X", color="k", ms=10, label="wrong detection")
    outcome = "success" if record["success"] else record["failure"]
    ttr = "" if record["ttr"] is None else f", {record['ttr']:.1f} s"
    ax.set_title(f"{record['method']}: {outcome}{ttr}, SPL {100 * record['spl']:.0f} %", fontsize=9)
    ax.set_xlim(extent[0], extent[1])
    ax.set_ylim(extent[2], extent[3])
    ax.set_aspect("equal")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.legend(fontsize=6, loc="upper right")


def plot_trajectory(scene, record: dict, path) -> None:
    """trajectory.png of one episode (see draw_trajectory)."""
    from matplotlib.figure import Figure

    fig = Figure(figsize=(6.0, 5.0))
    draw_trajectory(fig.subplots(), scene, record)
    fig.tight_layout()
    fig.savefig(pathlib.Path(path), dpi=120)


def plot_trajectories(scene, records: list[dict], path) -> None:
    """trajectories.png of a run: every episode of `records` (one scene) side by side."""
    from matplotlib.figure import Figure

    if not records:
        raise ValueError("records: nothing to plot")
    cols = min(3, len(records))
    rows = -(-len(records) // cols)
    fig = Figure(figsize=(5.0 * cols, 3.8 * rows))
    axes = fig.subplots(rows, cols, squeeze=False)
    for ax, record in zip(axes.flat, records):
        draw_trajectory(ax, scene, record, colorbar=False)
    for ax in list(axes.flat)[len(records):]:
        ax.axis("off")
    fig.tight_layout()
    fig.savefig(pathlib.Path(path), dpi=110)


def plot_success_rates(rows: list[dict], path) -> None:
    """Bars of SR with their Wilson intervals, grouped by map, one colour per method.

    rows: dicts with "method", "map", "sr", "sr_low", "sr_high", "episodes".
    """
    from matplotlib.figure import Figure

    if not rows:
        raise ValueError("rows: nothing to plot")
    maps = list(dict.fromkeys(r["map"] for r in rows))
    methods = list(dict.fromkeys(r["method"] for r in rows))
    fig = Figure(figsize=(1.6 + 1.3 * len(maps) * max(len(methods), 1) / 2, 3.6))
    ax = fig.subplots()
    width = 0.8 / len(methods)
    for m, method in enumerate(methods):
        xs, ys, lo, hi, ns = [], [], [], [], []
        for i, name in enumerate(maps):
            row = next((r for r in rows if r["map"] == name and r["method"] == method), None)
            if row is None:
                continue
            xs.append(i + (m - (len(methods) - 1) / 2) * width)
            ys.append(100 * row["sr"])
            lo.append(100 * (row["sr"] - row["sr_low"]))
            hi.append(100 * (row["sr_high"] - row["sr"]))
            ns.append(row["episodes"])
        ax.bar(xs, ys, width, yerr=[lo, hi], capsize=3, label=method)
    ax.set_xticks(range(len(maps)), [f"{name} map" for name in maps])
    ax.set_ylabel("success rate (%) with 95 % Wilson interval")
    ax.set_ylim(0, 105)
    ax.grid(axis="y", alpha=0.3)
    ax.legend(fontsize=7, ncol=min(len(methods), 5))
    fig.tight_layout()
    fig.savefig(pathlib.Path(path), dpi=120)


# Vertical lines of the perception plot: (label, colour, line style) per event.
EVENT_STYLE = {"first_pixels": ("first pixels", "#7f7f7f", ":"),
               "target_room_entry": ("target room entry", "#8c564b", "-."),
               "first_voxels": ("first voxels", "#1f77b4", "--"),
               "first_detection": ("first detection", "#ff7f0e", "--"),
               "confirmation": ("confirmation", "#2ca02c", "-")}


def draw_perception(ax_relevance, ax_counts, record: dict) -> None:
    """The perception trace of an episode record (vista.explore.trace) on two Axes sharing time:
    the target voxels' mean and max relevance per replan with detect.threshold and
    detect.confirm_relevance; their count and view sectors with min_voxels and min_view_bins;
    vertical lines at the events (first pixels, target room entry, first voxels, first
    detection, confirmation), whose times the title lists too (events at one time overlap).
    Records without a trace (an earlier schema) draw what they hold."""
    from vista.explore.trace import detect_config_of, events

    replans = record["replans"]
    t = np.array([r["time"] for r in replans], dtype=np.float64)
    mean = np.array([np.nan if r["target_relevance"] is None else r["target_relevance"] for r in replans])
    peak = np.array([np.nan if r.get("target_max_relevance") is None else r["target_max_relevance"] for r in replans])
    voxels = np.array([r["target_voxels"] for r in replans], dtype=np.float64)
    ax_relevance.plot(t, mean, "o-", ms=3, color="#1f77b4", label="target mean relevance")
    if "trace" in record:
        ax_relevance.plot(t, peak, "^-", ms=3, color="#d62728", label="target max relevance")
    try:
        rule = detect_config_of(record)
    except ValueError:  # a hand-made record without its config: no thresholds to draw
        rule = None
    if rule is not None:
        ax_relevance.axhline(rule.threshold, color="k", lw=0.8, ls="--", label=f"detect.threshold {rule.threshold:g}")
        ax_relevance.axhline(rule.confirm_relevance, color="k", lw=0.8, ls="-",
                             label=f"detect.confirm_relevance {rule.confirm_relevance:g}")
    ax_counts.plot(t, voxels, "o-", ms=3, color="#9467bd", label="target voxels")
    if rule is not None:
        ax_counts.axhline(rule.min_voxels, color="#9467bd", lw=0.8, ls="--",
                          label=f"detect.min_voxels {rule.min_voxels}")
    if "trace" in record:
        sectors = np.array([r["target_view_sectors"] for r in replans], dtype=np.float64)
        ax_counts.step(t, sectors, where="post", color="#17becf", label="target view sectors")
        if rule is not None:
            ax_counts.axhline(rule.min_view_bins, color="#17becf", lw=0.8, ls="--",
                              label=f"detect.min_view_bins {rule.min_view_bins}")
    happened = {**events(record), "target_room_entry": record["target_room_entry"]}
    summary = []
    for key, (label, colour, style) in EVENT_STYLE.items():
        when = happened[key]
        if key == "first_pixels" and "trace" not in record:
            summary.append(f"{label} n/a")
            continue
        summary.append(f"{label} {'never' if when is None else f'{when:.1f} s'}")
        if when is None:
            continue
        for ax in (ax_relevance, ax_counts):
            ax.axvline(when, color=colour, ls=style, lw=1.2, label=label if ax is ax_relevance else None)
    outcome = "success" if record["success"] else record["failure"]
    title = f"{record['method']}: {outcome} at {record['end_time']:.1f} s"
    ax_relevance.set_title(title + "\n" + ", ".join(summary), fontsize=8)
    ax_relevance.set_ylabel("relevance")
    ax_relevance.set_ylim(0.0, 1.05)
    ax_relevance.grid(alpha=0.3)
    ax_relevance.legend(fontsize=6, loc="upper left", bbox_to_anchor=(1.01, 1.0))
    ax_counts.set_xlabel("time (s)")
    ax_counts.set_ylabel("count")
    end = float(record["end_time"])
    ax_counts.set_xlim(-0.02 * end - 0.2, 1.02 * end + 0.2)  # lines at the start and the end stay in view
    ax_counts.grid(alpha=0.3)
    ax_counts.legend(fontsize=6, loc="upper left", bbox_to_anchor=(1.01, 1.0))


def plot_perception(record: dict, path) -> None:
    """perception.png of one episode (see draw_perception)."""
    from matplotlib.figure import Figure

    fig = Figure(figsize=(8.5, 5.5))
    ax_relevance, ax_counts = fig.subplots(2, 1, sharex=True, gridspec_kw={"height_ratios": [3, 2]})
    draw_perception(ax_relevance, ax_counts, record)
    fig.tight_layout()
    fig.savefig(pathlib.Path(path), dpi=120)
