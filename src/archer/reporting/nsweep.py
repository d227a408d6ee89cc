"""The N-sweep's table and figure (``archer n-sweep``), from its summary only."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

from archer.experiments.storage import atomic_write, write_json


def nsweep_markdown(summary: dict[str, Any]) -> str:
    """One row per noise × drag cell: mean first hit (solved %) per N, and the winning N."""
    ns = summary["n_values"]
    head = ["drag", "obs noise", *(f"N = {n}" for n in ns), "best N", "final d, N=3 / N=8 [m]"]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for cell in summary["cells"]:
        by_n = cell["by_n"]
        cells = [
            f"{by_n[str(n)]['mean_first_hit']:.2f} ({100 * by_n[str(n)]['solved']:.0f}%)"
            for n in ns
        ]
        d60 = f"{by_n['3']['mean_d_final']:.4f} / {by_n['8']['mean_d_final']:.4f}"
        lines.append(
            f"| {'on' if cell['drag'] else 'off'} | {100 * cell['noise']:g} cm | "
            + " | ".join(cells)
            + f" | **{cell['winner']}** | {d60} |"
        )
    return "\n".join(lines) + "\n"


def write_nsweep(summary: dict[str, Any], out: Path) -> list[Path]:
    """``nsweep.json``, ``nsweep.md`` and ``nsweep.png`` in ``out``."""
    out = Path(out)
    paths = [out / "nsweep.json", out / "nsweep.md", out / "nsweep.png"]
    write_json(paths[0], summary)
    with atomic_write(paths[1]) as handle:
        handle.write(nsweep_markdown(summary))
    plot_nsweep(summary, paths[2])
    return paths


def plot_nsweep(summary: dict[str, Any], path: Path) -> None:
    """Mean first-hit trial and mean final distance against the noise, one line per N.

    Columns: drag off / on. The winning N of each cell (lowest mean first hit) is ringed.
    """
    ns = summary["n_values"]
    fig, axes = plt.subplots(2, 2, figsize=(10, 7), dpi=120, sharex=True)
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
        f"ARCHER (published rule) with N best trials: {summary['config']['sessions']} sessions "
        "per point; ringed: the N with the lowest mean first hit",
        fontsize=10,
    )
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)
