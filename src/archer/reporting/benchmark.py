"""``archer benchmark``'s tables and figures, computed from the stored sessions only.

Per scenario × learner (all on the truth, the noise-free outcome of the commanded θ):

- ``solved``: fraction of sessions with a hit (< 5 cm) within the budget;
- ``median_first_hit`` / ``p90_first_hit``: observed values of the first-hit trial, ``None``
  where that quantile is unsolved (:func:`archer.reporting.summary.quantile_or_none`);
- ``mean_first_hit``: mean first-hit trial, an unsolved session counting as budget + 1;
- ``mean_d@k``: mean distance at trial k ∈ {5, 10, 20, 60}, each distance clipped at 2 m so
  one wild shot (the published ARCHER once shot at > 2,000 m/s) does not hide the rest; the
  wild shots are counted separately in ``absurd_sessions`` (‖θ‖ > 100 m/s) and
  ``nonfinite_sessions``;
- ``wall_s``: total seconds spent in the learner's sessions (learner + task), and per session;
- ``safeguards``: the learner's counters summed over sessions, and ``sessions_with_safeguards``.
"""

from __future__ import annotations

import csv
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

from archer.benchmark.learners import NOTES
from archer.benchmark.scenarios import SCENARIOS
from archer.benchmark.store import BenchmarkStore, SessionRecord
from archer.experiments.storage import atomic_write, write_json
from archer.reporting.summary import first_hits, quantile_or_none

CHECKPOINTS = (5, 10, 20, 60)
CLIP = 2.0  # metres
ABSURD_SPEED = 100.0  # m/s
COLUMNS = (
    "scenario",
    "learner",
    "solved",
    "median_first_hit",
    "p90_first_hit",
    "mean_first_hit",
    *(f"mean_d@{k}" for k in CHECKPOINTS),
    "wall_s",
    "ms_per_session",
    "absurd_sessions",
    "nonfinite_sessions",
    "sessions_with_safeguards",
)


def summarise_records(records: Sequence[SessionRecord], radius: float) -> dict[str, Any]:
    """The row of one scenario × learner (module docstring)."""
    truth = np.array([r.truth for r in records])
    trials = truth.shape[1]
    hits = first_hits(np.nan_to_num(truth, nan=np.inf), radius)
    wall = float(sum(r.wall_s for r in records))
    counters: dict[str, int] = {}
    for r in records:
        for key, value in r.counters.items():
            counters[key] = counters.get(key, 0) + value
    row: dict[str, Any] = {
        "sessions": len(records),
        "solved": float(np.isfinite(hits).mean()),
        "median_first_hit": quantile_or_none(hits, 0.5),
        "p90_first_hit": quantile_or_none(hits, 0.9),
        "mean_first_hit": float(np.where(np.isfinite(hits), hits, trials + 1).mean()),
    }
    clipped = np.minimum(np.nan_to_num(truth, nan=CLIP), CLIP)
    for k in CHECKPOINTS:
        row[f"mean_d@{k}"] = float(clipped[:, k - 1].mean()) if k <= trials else None
    row["mean_d_final"] = float(clipped[:, -1].mean())
    row.update(
        wall_s=wall,
        ms_per_session=1000 * wall / len(records),
        absurd_sessions=int(sum(r.max_speed > ABSURD_SPEED for r in records)),
        nonfinite_sessions=int(sum(r.nonfinite for r in records)),
        sessions_with_safeguards=int(sum(bool(r.counters) for r in records)),
        safeguards=counters,
        curve=clipped.mean(axis=0).tolist(),
        median_curve=np.median(clipped, axis=0).tolist(),
    )
    return row


def summarise(store: BenchmarkStore) -> dict[str, Any]:
    """Every scenario × learner of the stored run: ``{"config", "skipped", "rows"}``."""
    config = store.config()
    skipped = store.meta("skipped", {})
    rows = []
    for scenario in config["scenarios"]:
        for learner in config["learners"]:
            if learner in skipped:
                continue
            records = store.records(scenario, learner)
            if len(records) != config["sessions"]:
                raise ValueError(
                    f"{store.path}: {scenario} × {learner} has {len(records)} of "
                    f"{config['sessions']} sessions; run the benchmark again to complete it"
                )
            rows.append(
                {
                    "scenario": scenario,
                    "learner": learner,
                    **summarise_records(records, config["radius"]),
                }
            )
    return {"config": config, "skipped": skipped, "machine": store.meta("machine"), "rows": rows}


def _cell(value: Any, key: str) -> str:
    if value is None:
        return "never" if "first_hit" in key else "-"
    if key == "solved":
        return f"{100 * value:.1f}%"
    if key.startswith("mean_d@"):
        return f"{value:.4f}"
    if key == "mean_first_hit":
        return f"{value:.2f}"
    if key == "wall_s":
        return f"{value:.1f}"
    if key == "ms_per_session":
        return f"{value:.1f}"
    if isinstance(value, float):
        return f"{value:g}"
    return str(value)


def markdown_table(summary: dict[str, Any]) -> str:
    """The table as GitHub Markdown, one block per scenario."""
    header = [
        "learner",
        "solved ≤ 60",
        "median 1st hit",
        "p90 1st hit",
        "mean 1st hit",
        *(f"d@{k} [m]" for k in CHECKPOINTS),
        "wall [s]",
        "absurd / NaN",
    ]
    keys = [
        "learner",
        "solved",
        "median_first_hit",
        "p90_first_hit",
        "mean_first_hit",
        *(f"mean_d@{k}" for k in CHECKPOINTS),
        "wall_s",
    ]
    lines = []
    for scenario in summary["config"]["scenarios"]:
        rows = [r for r in summary["rows"] if r["scenario"] == scenario]
        lines.append(f"**{scenario}**: {SCENARIOS[scenario].description}\n")
        lines.append("| " + " | ".join(header) + " |")
        lines.append("|" + "---|" * len(header))
        for r in rows:
            cells = [_cell(r[k], k) for k in keys]
            cells.append(f"{r['absurd_sessions']} / {r['nonfinite_sessions']}")
            lines.append("| " + " | ".join(cells) + " |")
        lines.append("")
    present = {r["learner"] for r in summary["rows"]}
    for name, note in NOTES.items():
        if name in present:
            lines.append(f"{name}: {note}.\n")
    if summary["skipped"]:
        skipped = ", ".join(
            f'{n} (pip install "archer[{e}]")' for n, e in summary["skipped"].items()
        )
        lines.append(f"Skipped, optional package not installed: {skipped}.\n")
    return "\n".join(lines)


def write_tables(summary: dict[str, Any], out: Path) -> list[Path]:
    """``benchmark.csv``, ``benchmark.json`` and ``benchmark.md`` in ``out``."""
    out = Path(out)
    paths = [out / "benchmark.csv", out / "benchmark.json", out / "benchmark.md"]
    with atomic_write(paths[0]) as handle:
        writer = csv.writer(handle)
        writer.writerow([*COLUMNS, "safeguards"])
        for r in summary["rows"]:
            writer.writerow(
                [_csv(r[c]) for c in COLUMNS]
                + [";".join(f"{k}={v}" for k, v in sorted(r["safeguards"].items()))]
            )
    write_json(paths[1], summary)
    with atomic_write(paths[2]) as handle:
        handle.write(markdown_table(summary))
    return paths


def _csv(value: Any) -> str:
    return "" if value is None else repr(value) if isinstance(value, float) else str(value)


def plot_scenario(summary: dict[str, Any], scenario: str, path: Path) -> None:
    """Learning curves of one scenario: mean truth distance (clipped at 2 m) per trial, log y."""
    rows = [r for r in summary["rows"] if r["scenario"] == scenario]
    fig, ax = plt.subplots(figsize=(7, 4.5), dpi=120)
    for r in rows:
        curve = np.maximum(np.array(r["curve"]), 1e-4)
        ax.plot(
            range(1, len(curve) + 1),
            curve,
            lw=2 if "archer" in r["learner"] else 1.3,
            label=r["learner"],
        )
    radius = summary["config"]["radius"]
    ax.axhline(radius, color="0.3", ls="--", lw=1, label=f"{100 * radius:g} cm")
    ax.set_yscale("log")
    ax.set_ylim(1e-4, CLIP * 1.2)
    ax.set_xlabel("trial")
    ax.set_ylabel("mean distance of the commanded θ (truth) [m]")
    ax.set_title(
        f"{scenario}: {SCENARIOS[scenario].description} ({summary['config']['sessions']} sessions)",
        fontsize=10,
    )
    ax.grid(alpha=0.3, which="both")
    ax.legend(fontsize=8, ncol=2)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)


def write_figures(summary: dict[str, Any], out: Path) -> list[Path]:
    """One ``curves_<scenario>.png`` per scenario in ``out``."""
    paths = []
    for scenario in summary["config"]["scenarios"]:
        path = Path(out) / f"curves_{scenario}.png"
        plot_scenario(summary, scenario, path)
        paths.append(path)
    return paths
