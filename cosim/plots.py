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
from interface.vehicle import side_view  # noqa: E402

MODE_COLOURS = ("tab:blue", "tab:orange", "tab:green", "tab:purple", "tab:red")


def filmstrip(path: str | Path, traj: np.ndarray, profile: np.ndarray, vehicle: Mapping[str, Any],
              frames: int = 8, title: str = "") -> None:
    """Side views of the vehicle over the terrain at evenly spaced times (the paper's Fig. 6)."""
    times = traj["time"]
    picks = np.unique(np.linspace(0, len(times) - 1, frames).round().astype(int))
    cols = 4
    rows = int(np.ceil(len(picks) / cols))
    fig, axes = plt.subplots(rows, cols, figsize=(4 * cols, 2.6 * rows), squeeze=False)
    r = vehicle["wheel_radius"]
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


def signal_plot(path: str | Path, traj: np.ndarray, title: str = "") -> None:
    """Mode, bend angle, extensions and wheel speeds over time."""
    t = traj["time"]
    names = traj.dtype.names
    fig, axes = plt.subplots(4, 1, figsize=(10, 9), sharex=True)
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
    axes[3].set_xlabel("time [s]")
    axes[3].legend(fontsize=7, ncol=6)
    if title:
        fig.suptitle(title)
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)
