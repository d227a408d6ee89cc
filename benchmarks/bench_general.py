"""Beyond archery: the ``general`` study, per-task solved fraction, mean first hit, data profiles.

Run from the source checkout::

    nice -n 10 python benchmarks/bench_general.py [--sessions 10] [--store general.sqlite]
        [--study general_heldout]

It runs the shipped study ``general`` (``src/archer/studies/general.toml``), or the twenty
held-out Moré–Garbow–Hillstrom problems of ``general_heldout``, through the engine
(``-j 1`` by default), then prints, per task × learner, the fraction of sessions solved within
the budget and the mean first hit (an unsolved session counts as budget + 1), and draws the
Moré–Wild data profiles [MW09]: for τ ∈ {10⁻¹, 10⁻³, 10⁻⁵}, the fraction of (task, session)
problems a learner solves, f ≤ f_L + τ (f(θ₀) − f_L) on the noise-free residual, within
α (d + 1) evaluations, α = 5, 10, 20, 50 simplex gradients. f_L is the smaller of the task's
known least value and the best any learner found on that problem (as Moré and Wild do).
"""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

import numpy as np

from archer.reporting.metrics import load_cells
from archer.results.store import open_results
from archer.runs.sweep import sweep
from archer.studies import load_study, select
from archer.tasks.noise import core_task
from archer.tasks.presets import make_task

TAUS = (1e-1, 1e-3, 1e-5)
BUDGETS = (5, 10, 20, 50)


def profiles(cells: list[Any]) -> dict[float, dict[str, list[float]]]:
    """τ → learner → the fraction of problems solved within each budget of BUDGETS."""
    by_task: dict[str, dict[str, Any]] = {}
    for cell in cells:
        by_task.setdefault(cell.task, {})[cell.learner] = cell
    out: dict[float, dict[str, list[float]]] = {tau: {} for tau in TAUS}
    counts: dict[str, dict[float, np.ndarray]] = {}
    total = 0
    for task, learners in by_task.items():
        core: Any = core_task(make_task(task, 0))
        f0, dim = core.f0, core.theta_dim
        f = {name: c.truth**2 for name, c in learners.items()}  # (sessions, budget)
        f_least = np.minimum(core.f_least, np.min([v.min(axis=1) for v in f.values()], axis=0))
        total += f_least.size
        for name, values in f.items():
            for tau in TAUS:
                bound = f_least + tau * (f0 - f_least)
                hit = values <= bound[:, None]
                first = np.where(hit.any(axis=1), hit.argmax(axis=1) + 1, np.inf)
                solved = np.array([(first <= b * (dim + 1)).sum() for b in BUDGETS])
                counts.setdefault(name, {}).setdefault(tau, np.zeros(len(BUDGETS)))
                counts[name][tau] += solved
    for name, per_tau in counts.items():
        for tau, solved in per_tau.items():
            out[tau][name] = (solved / total).tolist()
    return out


def main() -> None:
    """Run the study, print the tables, save the data-profile figure."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sessions", type=int, default=10, help="sessions per cell")
    parser.add_argument("--store", type=Path, help="default: archer-results/STUDY.sqlite")
    parser.add_argument("--jobs", type=int, default=1, help="worker processes")
    parser.add_argument("--figure", type=Path, help="default: docs/img/STUDY_profiles.png")
    parser.add_argument("--learner", action="append", default=[], help="only this learner")
    parser.add_argument(
        "--study", default="general", choices=("general", "general_heldout"), help="which study"
    )
    args = parser.parse_args()
    args.store = args.store or Path(f"archer-results/{args.study}.sqlite")
    args.figure = args.figure or Path(f"docs/img/{args.study}_profiles.png")
    config = select(load_study(args.study), learners=args.learner)
    config.update(seeds=args.sessions)
    backend = "sequential" if args.jobs == 1 else "loky"
    sweep(config, args.store, resume=True, n_jobs=args.jobs, backend=backend)
    with open_results(args.store) as db:
        cells = load_cells(db)
    learners = list(dict.fromkeys(c.learner for c in cells))
    budget = cells[0].budget
    print(f"mean first hit (solved fraction), {args.sessions} sessions × {budget} trials")
    print("| task | " + " | ".join(learners) + " |")
    print("|---|" + "---:|" * len(learners))
    table: dict[str, dict[str, str]] = {}
    for c in cells:
        hits = np.where(np.isfinite(c.first_hits), c.first_hits, budget + 1)
        solved = np.isfinite(c.first_hits).mean()
        table.setdefault(c.task, {})[c.learner] = f"{hits.mean():.1f} ({100 * solved:.0f}%)"
    for task, row in table.items():
        print(f"| {task} | " + " | ".join(row.get(name, "") for name in learners) + " |")
    data = profiles(cells)
    print("\nMoré–Wild data profiles: fraction of problems solved within α (d + 1) trials")
    print("| τ | learner | " + " | ".join(f"α = {b}" for b in BUDGETS) + " |")
    print("|---|---|" + "---:|" * len(BUDGETS))
    for tau, rows in data.items():
        for name in learners:
            values = " | ".join(f"{v:.2f}" for v in rows[name])
            print(f"| {tau:g} | {name} | {values} |")
    draw(data, learners, args.figure)


def draw(data: dict[float, dict[str, list[float]]], learners: list[str], path: Path) -> None:
    """One panel per τ: solved fraction against the budget in simplex gradients."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, len(TAUS), figsize=(12, 3.6), sharey=True)
    for ax, (tau, rows) in zip(axes, data.items(), strict=True):
        for name in learners:
            ax.plot(BUDGETS, rows[name], marker="o", label=name)
        ax.set_xscale("log")
        ax.set_xticks(BUDGETS, [str(b) for b in BUDGETS])
        ax.set_xticks([], minor=True)
        ax.set_title(f"τ = {tau:g}")
        ax.set_xlabel("budget α (simplex gradients)")
        ax.grid(alpha=0.3)
    axes[0].set_ylabel("fraction of problems solved")
    axes[-1].legend(fontsize=8)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    print(f"figure: {path}")


if __name__ == "__main__":
    main()
