"""The paper's figures, drawn from stored results (never recomputed here).

The axes follow the paper: Fig. 3 plots "Distance to target [m]" against the "Number of
rollouts"; Fig. 2 draws the arrow trajectories in (x1, x2, x3) metres with x1 lateral, x2 along
the shot (towards −D, as on the paper's axis) and x3 up.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt

from archer._validation import Array

COLOURS = {"power": "tab:blue", "archer": "tab:red"}
LABELS = {"power": "PoWER", "archer": "ARCHER"}


def plot_learning_curves(
    curves: Mapping[str, tuple[Array, Array]],
    path: Path,
    title: str = "Distance to the target over rollouts",
    n_sessions: int | None = None,
) -> None:
    """Fig. 3: mean ± one standard deviation of the per-trial distance, one line per learner.

    Args:
        curves: per learner, ``(mean, std)`` arrays of length T (trial 1..T).
        path: where to save the PNG.
        title: the axes title.
        n_sessions: number of sessions behind the curves, shown in the legend.
    """
    fig, ax = plt.subplots(figsize=(7, 4.5), dpi=120)
    for name, (mean, std) in curves.items():
        trials = range(1, len(mean) + 1)
        colour = COLOURS.get(name)
        label = LABELS.get(name, name)
        if n_sessions:
            label += f" ({n_sessions} sessions)"
        ax.plot(trials, mean, color=colour, lw=2, label=label)
        ax.fill_between(trials, mean - std, mean + std, color=colour, alpha=0.2, lw=0)
    ax.set_xlabel("Number of rollouts")
    ax.set_ylabel("Distance to target [m]")
    ax.set_xlim(0, max(len(m) for m, _ in curves.values()))
    ax.set_ylim(0, 0.5)
    ax.set_title(title)
    ax.grid(alpha=0.3)
    ax.legend()
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)


def plot_trajectories(
    sessions: Mapping[str, Sequence[Array]],
    path: Path,
    distance: float,
    face_radius: float,
    success_radius: float,
    target_height: float = 0.0,
) -> None:
    """Fig. 2: one panel per learner with every trial's 3D arrow trajectory.

    Args:
        sessions: per learner, the trajectories of its trials in order, each of shape (n, 3)
            in (forward, lateral, up) metres; the last one is highlighted.
        path: where to save the PNG.
        distance: D, the target plane's distance, metres.
        face_radius: the target face's radius, metres.
        success_radius: the inner ring that ends the session, metres.
        target_height: height of the target centre, metres.
    """
    import numpy as np

    fig = plt.figure(figsize=(6 * len(sessions), 5.5), dpi=110)
    angle = np.linspace(0, 2 * np.pi, 120)
    for k, (name, trajectories) in enumerate(sessions.items()):
        ax = fig.add_subplot(1, len(sessions), k + 1, projection="3d")
        for i, points in enumerate(trajectories):
            last = i == len(trajectories) - 1
            ax.plot(
                points[:, 1],
                -points[:, 0],
                points[:, 2],
                color="tab:green" if last else "0.55",
                lw=2.5 if last else 0.8,
                alpha=1.0 if last else 0.7,
                label="final trial" if last else ("earlier trials" if i == 0 else None),
            )
        for radius, colour in ((face_radius, "goldenrod"), (success_radius, "tab:red")):
            ax.plot(
                radius * np.cos(angle),
                np.full_like(angle, -distance),
                target_height + radius * np.sin(angle),
                color=colour,
                lw=1.5,
            )
        ax.set_xlabel("x1 [m]")
        ax.set_ylabel("x2 [m]")
        ax.set_zlabel("x3 [m]")
        ax.set_title(f"{LABELS.get(name, name)}: {len(trajectories)} trials")
        ax.view_init(elev=20, azim=-60)
        ax.legend(loc="upper left", fontsize=8)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)
