"""Pictures of a run, drawn from its trajectory alone (so every coupling gets the same ones)."""
from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.patches import Circle, Polygon  # noqa: E402

from interface.signals import MODES, mode_name  # noqa: E402
from interface.relief import Relief  # noqa: E402
from interface.vehicle import rear_view, side_view, top_view  # noqa: E402

MODE_COLOURS = ("tab:blue", "tab:orange", "tab:green", "tab:purple", "tab:red")


def filmstrip(path: str | Path, traj: np.ndarray, profile: np.ndarray, vehicle: Mapping[str, Any],
              frames: int = 8, title: str = "", relief: Relief | None = None) -> None:
    """Side views of the vehicle over the terrain at evenly spaced times (the paper's Fig. 6),
    each with a view from above (heading, y) and from behind (roll) under it, where the
    trajectory holds y, yaw and roll; the ground from behind is the relief's (the profile's,
    level across, without one)."""
    times = traj["time"]
    picks = np.unique(np.linspace(0, len(times) - 1, frames).round().astype(int))
    cols = 4
    rows = int(np.ceil(len(picks) / cols))
    views = 3 if {"y", "yaw", "roll"} <= set(traj.dtype.names) else 1
    heights = [2.6, 2.0, 2.0][:views] * rows
    fig, all_axes = plt.subplots(rows * views, cols, figsize=(4 * cols, sum(heights)), squeeze=False,
                                 gridspec_kw={"height_ratios": heights})
    axes = all_axes[::views]
    r = vehicle["wheel_radius"]
    if views == 3:
        for k, i in enumerate(picks):
            row, block = traj[i], k // cols * views
            _top_view(all_axes[block + 1, k % cols], row, vehicle, profile, relief)
            _rear_view(all_axes[block + 2, k % cols], row, vehicle, profile, relief)
        for k in range(len(picks), rows * cols):
            for view in (1, 2):
                all_axes[k // cols * views + view, k % cols].axis("off")
    for ax, i in zip(axes.flat, picks):
        row = traj[i]
        view = side_view(vehicle, row["x"], row["z"], row["pitch"], row["bend_angle"],
                         row["ext_front"], row["ext_rear"])
        mode = int(row["mode"]) if "mode" in traj.dtype.names else 0
        colour = MODE_COLOURS[mode % len(MODE_COLOURS)]
        ax.fill_between(profile[:, 0], profile[:, 1], profile[:, 1].min() - 0.5, color="0.8", lw=0)
        ax.plot(profile[:, 0], profile[:, 1], color="0.3", lw=1)
        for outline in view["modules"]:
            ax.add_patch(Polygon(outline, closed=True, fc=colour, ec="k", alpha=0.7))
        for centre in view["axles"]:
            ax.add_patch(Circle(centre, r, fc="0.2", ec="k", alpha=0.8))
        centre_x = row["x"]
        ax.set_xlim(centre_x - 1.6, centre_x + 1.8)
        ax.set_ylim(min(profile[:, 1].min(), row["z"] - 1.0) - 0.1, row["z"] + 1.2)
        ax.set_aspect("equal")
        stage = int(row["stage"]) if "stage" in traj.dtype.names else 0
        ax.set_title(f"t = {row['time']:.1f} s  {mode_name(mode)} / {stage}", fontsize=9, color=colour)
        ax.tick_params(labelsize=7)
    for ax in list(axes.flat)[len(picks):]:
        ax.axis("off")
    if title:
        fig.suptitle(title)
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)


def _top_view(ax, row, vehicle: Mapping[str, Any], profile: np.ndarray, relief: Relief | None) -> None:
    view = top_view(vehicle, row["x"], row["y"], row["yaw"], row["pitch"], row["bend_angle"], row["ext_front"],
                    row["ext_rear"])
    colour = MODE_COLOURS[int(row["mode"]) % len(MODE_COLOURS)] if "mode" in row.dtype.names else "tab:blue"
    xs = np.linspace(row["x"] - 1.6, row["x"] + 1.8, 120)
    ys = np.linspace(-1.2, 1.2, 60) + row["y"]
    grid_x, grid_y = np.meshgrid(xs, ys)
    heights = relief.height(grid_x, grid_y) if relief is not None else np.interp(grid_x, profile[:, 0], profile[:, 1])
    ax.pcolormesh(grid_x, grid_y, heights, cmap="Greys", shading="auto", alpha=0.6)
    ax.axhline(0.0, color="0.5", lw=0.6, ls="--")  # the start's centre line
    for outline in view["modules"]:
        ax.add_patch(Polygon(outline, closed=True, fc=colour, ec="k", alpha=0.7))
    for outline in view["wheels"]:
        ax.add_patch(Polygon(outline, closed=True, fc="0.2", ec="k", alpha=0.8))
    ax.set_xlim(xs[0], xs[-1])
    ax.set_ylim(ys[0], ys[-1])
    ax.set_aspect("equal")
    ax.set_title(f"from above: y = {row['y']:+.3f} m, yaw = {np.degrees(row['yaw']):+.1f} deg", fontsize=8)
    ax.tick_params(labelsize=7)


def _rear_view(ax, row, vehicle: Mapping[str, Any], profile: np.ndarray, relief: Relief | None) -> None:
    view = rear_view(vehicle, row["y"], row["z"], row["roll"])
    colour = MODE_COLOURS[int(row["mode"]) % len(MODE_COLOURS)] if "mode" in row.dtype.names else "tab:blue"
    ys = np.linspace(row["y"] - 1.0, row["y"] + 1.0, 100)
    ground = (relief.height(np.full_like(ys, row["x"]), ys) if relief is not None
              else np.full_like(ys, np.interp(row["x"], profile[:, 0], profile[:, 1])))
    ax.fill_between(ys, ground, ground.min() - 0.5, color="0.8", lw=0)
    ax.plot(ys, ground, color="0.3", lw=1)
    ax.add_patch(Polygon(view["section"], closed=True, fc=colour, ec="k", alpha=0.7))
    for centre in view["wheels"]:
        ax.add_patch(Circle(centre, vehicle["wheel_radius"], fc="0.2", ec="k", alpha=0.8))
    ax.set_xlim(ys[-1], ys[0])  # seen from behind: +y (left) on the left
    ax.set_ylim(row["z"] - 0.6, row["z"] + 0.5)
    ax.set_aspect("equal")
    ax.set_title(f"from behind (middle axle): roll = {np.degrees(row['roll']):+.1f} deg", fontsize=8)
    ax.tick_params(labelsize=7)


def signal_plot(path: str | Path, traj: np.ndarray, title: str = "") -> None:
    """Mode, bend angle, extensions, wheel speeds over time, and roll, yaw and y where the
    trajectory holds them."""
    t = traj["time"]
    names = traj.dtype.names
    heading = {"roll", "yaw", "y"} <= set(names)
    fig, axes = plt.subplots(5 if heading else 4, 1, figsize=(10, 11 if heading else 9), sharex=True)
    if "mode" in names:
        axes[0].step(t, traj["mode"], where="post", label="mode")
        axes[0].step(t, traj["stage"] / 10.0 + traj["mode"], where="post", lw=0.8, label="mode + stage/10")
        axes[0].set_yticks(range(len(MODES)), MODES, fontsize=8)
        axes[0].legend(fontsize=8, loc="upper left")
    axes[1].plot(t, np.degrees(traj["bend_angle"]), label="bend angle")
    axes[1].plot(t, np.degrees(traj["pitch"]), label="middle pitch (truth)")
    axes[1].set_ylabel("deg")
    axes[1].legend(fontsize=8)
    axes[2].plot(t, traj["ext_front"], label="front extension")
    axes[2].plot(t, traj["ext_rear"], label="rear extension")
    axes[2].set_ylabel("m")
    axes[2].legend(fontsize=8)
    for i in range(1, 7):
        axes[3].plot(t, traj[f"wheel_speed_{i}"], lw=0.8, label=f"wheel {i}")
    axes[3].set_ylabel("rad/s")
    axes[3].legend(fontsize=7, ncol=6)
    if heading:
        axes[4].plot(t, np.degrees(traj["roll"]), label="middle roll (truth)")
        axes[4].plot(t, np.degrees(traj["yaw"]), label="middle yaw (truth)")
        axes[4].set_ylabel("deg")
        lateral = axes[4].twinx()
        lateral.plot(t, traj["y"], color="tab:green", label="y (truth)")
        lateral.set_ylabel("y [m]")
        lines = axes[4].get_legend_handles_labels()
        more = lateral.get_legend_handles_labels()
        axes[4].legend(lines[0] + more[0], lines[1] + more[1], fontsize=8, loc="upper left")
    axes[-1].set_xlabel("time [s]")
    if title:
        fig.suptitle(title)
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)
