"""Figures, drawn from stored results only (never recomputed here).

Drawn with Matplotlib's object-oriented API (``matplotlib.figure.Figure``): no backend is chosen
and no global state is changed, so importing this module changes nothing for its importer.

The paper's axes: Fig. 3 plots "Distance to target [m]" against the "Number of rollouts";
Fig. 2 draws the arrow trajectories in (x1, x2, x3) metres with x1 lateral, x2 along the shot
(towards −D, as on the paper's axis) and x3 up.
"""

from __future__ import annotations

import io
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
from matplotlib.figure import Figure

from archer._validation import Array
from archer.results.export import atomic_write_bytes

COLOURS = {"power": "tab:blue", "archer": "tab:red"}
LABELS = {"power": "PoWER", "archer": "ARCHER"}


def _save(fig: Figure, path: Path) -> None:
    """Save ``fig`` to ``path`` in the format its suffix names, through the atomic writer."""
    fig.tight_layout()
    buffer = io.BytesIO()
    fig.savefig(buffer, format=path.suffix.lstrip(".") or "png")
    atomic_write_bytes(path, buffer.getvalue())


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
    fig = Figure(figsize=(7, 4.5), dpi=120)
    ax = fig.add_subplot()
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
    _save(fig, path)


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
    fig = Figure(figsize=(6 * len(sessions), 5.5), dpi=110)
    angle = np.linspace(0, 2 * np.pi, 120)
    for k, (name, trajectories) in enumerate(sessions.items()):
        ax: Any = fig.add_subplot(1, len(sessions), k + 1, projection="3d")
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
    _save(fig, path)


def plot_task_curves(
    rows: Sequence[Mapping[str, Any]],
    path: Path,
    title: str,
    radius: float,
    clip: float,
) -> None:
    """One task's learning curves: mean truth distance (clipped) per trial, one line per learner.

    Args:
        rows: :func:`~archer.reporting.metrics.cell_row` rows of one task.
        path: where to save the PNG.
        title: the axes title.
        radius: the success radius, drawn as a dashed line.
        clip: the distance clip of the curves.
    """
    fig = Figure(figsize=(7, 4.5), dpi=120)
    ax = fig.add_subplot()
    for r in rows:
        curve = np.maximum(np.array(r["curve"]), 1e-4)
        wide = "archer" in r["learner"]
        ax.plot(range(1, len(curve) + 1), curve, lw=2 if wide else 1.3, label=r["learner"])
    ax.axhline(radius, color="0.3", ls="--", lw=1, label=f"{100 * radius:g} cm")
    ax.set_yscale("log")
    ax.set_ylim(1e-4, clip * 1.2)
    ax.set_xlabel("trial")
    ax.set_ylabel("mean distance of the commanded θ (truth) [m]")
    ax.set_title(title, fontsize=10)
    ax.grid(alpha=0.3, which="both")
    ax.legend(fontsize=8, ncol=2)
    _save(fig, path)


def plot_best_so_far(curves: Sequence[tuple[str, Array, float]], path: Path, title: str) -> None:
    """Median best-so-far truth distance per trial with the interquartile band, log scale.

    Args:
        curves: per cell, ``(label, best_so_far (sessions, trials), success radius)``.
        path: where to save the PNG.
        title: the axes title.
    """
    fig = Figure(figsize=(10, 5), dpi=120)
    ax = fig.add_subplot()
    floor = 1e-6  # distances below (a converged ARCHER reaches 0) are drawn at the floor
    for label, best, _ in curves:
        q25, q50, q75 = np.nanquantile(np.maximum(best, floor), [0.25, 0.5, 0.75], axis=0)
        trials = np.arange(1, q50.size + 1)
        (line,) = ax.plot(trials, q50, lw=1.8, label=f"{label} ({best.shape[0]})")
        ax.fill_between(trials, q25, q75, color=line.get_color(), alpha=0.15, lw=0)
    radius = float(np.median([r for _, _, r in curves]))
    ax.axhline(radius, color="0.3", ls="--", lw=1, label=f"success radius {radius:g} m")
    ax.set_yscale("log")
    ax.set_xlabel("Number of rollouts")
    ax.set_ylabel(f"Best distance so far [m] (noise-free; < {floor:g} drawn at {floor:g})")
    ax.set_title(title)
    ax.grid(alpha=0.3, which="both")
    ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.01, 1.0))
    _save(fig, path)


def plot_nsweep(summary: Mapping[str, Any], path: Path) -> None:
    """Mean first-hit trial and mean final distance against the noise, one line per N.

    Columns: drag off / on. The winning N of each cell (lowest mean first hit) is ringed.
    """
    ns = summary["n_values"]
    fig = Figure(figsize=(10, 7), dpi=120)
    axes = fig.subplots(2, 2, sharex=True)
    for col, drag in enumerate((False, True)):
        cells = [c for c in summary["cells"] if c["drag"] == drag]
        noise_cm = np.array([100 * c["noise"] for c in cells])
        for n in ns:
            first = [c["by_n"][str(n)]["mean_first_hit"] for c in cells]
            final = [max(c["by_n"][str(n)]["mean_d_final"], 1e-5) for c in cells]
            axes[0, col].plot(noise_cm, first, "o-", label=f"N = {n}")
            axes[1, col].plot(noise_cm, final, "o-", label=f"N = {n}")
        for c, x in zip(cells, noise_cm, strict=True):
            best = c["by_n"][str(c["winner"])]["mean_first_hit"]
            axes[0, col].scatter([x], [best], s=220, facecolors="none", edgecolors="k", lw=1.5)
        axes[0, col].set_title(f"drag + wind {'on' if drag else 'off'}")
        axes[0, col].set_ylabel("mean first-hit trial")
        axes[1, col].set_ylabel("mean distance at the last trial [m]")
        axes[1, col].set_yscale("log")
        axes[1, col].set_xlabel("observation noise σ_r [cm]")
        for ax in axes[:, col]:
            ax.grid(alpha=0.3, which="both")
    axes[0, 0].legend()
    fig.suptitle(
        f"ARCHER (published rule) with N best trials: {summary['sessions']} sessions per point; "
        "ringed: the N with the lowest mean first hit",
        fontsize=10,
    )
    _save(fig, path)
