"""Histogram of first hits, simulation versus robot preset, from bench_robot.py's stored CSV.

python benchmarks/bench_robot.py --csv docs/img/robot_first_hit.csv
python benchmarks/plot_robot.py docs/img/robot_first_hit.csv docs/img/robot_first_hit.png
"""

from __future__ import annotations

import argparse
import csv

import numpy as np
from matplotlib.figure import Figure

ROWS = {
    ("simulation (velocity θ, no noise)", "archer"): ("ARCHER, simulation", "tab:blue", "-"),
    ("robot (all three noises)", "archer"): ("ARCHER, robot preset", "tab:blue", "--"),
    ("simulation (velocity θ, no noise)", "power"): ("PoWER, simulation", "tab:orange", "-"),
    ("robot (all three noises)", "power"): ("PoWER, robot preset", "tab:orange", "--"),
}


def main(src: str, out: str) -> None:
    """Read the CSV, draw one step histogram per learner and scenario, mark the paper's counts."""
    firsts: dict[tuple[str, str], list[float]] = {key: [] for key in ROWS}
    with open(src, encoding="utf-8") as handle:
        for row in csv.DictReader(handle):
            key = (row["scenario"], row["learner"])
            if key in firsts:
                firsts[key].append(float(row["first_hit"]))
    fig = Figure(figsize=(7, 3.6))
    ax = fig.add_subplot()
    bins = np.arange(0.5, 62.5, 1.0)
    for key, (label, color, style) in ROWS.items():
        values = np.minimum(np.array(firsts[key]), 61)  # never within 60 trials: drawn at 61
        ax.hist(values, bins=bins, histtype="step", color=color, linestyle=style, label=label,
                density=True, linewidth=1.5)  # fmt: skip
    top = ax.get_ylim()[1] * 1.15
    ax.set_ylim(0, top)
    marks = ((5, "paper: ARCHER sim", 0.97), (10, "paper: ARCHER robot", 0.90),
             (19, "paper: PoWER sim", 0.83))  # fmt: skip
    for count, text, height in marks:
        ax.axvline(count, color="grey", linewidth=0.8, linestyle=":")
        ax.text(count + 0.4, top * height, text, fontsize=7, color="grey", va="top")
    n = len(next(iter(firsts.values())))
    ax.set_xlabel("first trial with the measured hit within 5 cm")
    ax.set_ylabel("share of sessions")
    ax.set_title(f"{n} sessions per curve (benchmarks/bench_robot.py)", fontsize=9)
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(out, dpi=120)


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("csv", help="the CSV that bench_robot.py --csv wrote")
    parser.add_argument("png", help="the figure to write")
    args = parser.parse_args()
    main(args.csv, args.png)
