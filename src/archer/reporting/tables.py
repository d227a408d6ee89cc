"""Tables of cell rows (:func:`archer.reporting.metrics.cell_row`): Markdown, CSV and JSON.

The benchmark's tables, the N-study's winner table and ``archer report`` all come from here.
"""

from __future__ import annotations

import csv
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from archer.reporting.metrics import CHECKPOINTS, Cell, cell_row
from archer.results.export import atomic_write, write_json

COLUMNS = (
    "task",
    "learner",
    "sessions",
    "solved",
    "median_first_hit",
    "p90_first_hit",
    "mean_first_hit",
    *(f"mean_d@{k}" for k in CHECKPOINTS),
    "wall_s",
    "ms_per_session",
    "absurd_sessions",
    "sessions_with_safeguards",
)


def format_cell(value: Any, key: str) -> str:
    """One value of a row as the tables show it."""
    if value is None:
        return "never" if "first_hit" in key else "-"
    if key == "solved":
        return f"{100 * value:.1f}%"
    if key.startswith("mean_d@") or key == "median_best_final":
        return f"{value:.4f}" if value >= 1e-4 or value == 0 else f"{value:.1e}"
    if key in ("mean_first_hit", "wall_s", "ms_per_session"):
        return f"{value:.2f}" if key == "mean_first_hit" else f"{value:.1f}"
    if isinstance(value, float):
        return f"{value:g}"
    return str(value)


TABLE_KEYS = (
    "solved",
    "median_first_hit",
    "p90_first_hit",
    "mean_first_hit",
    *(f"mean_d@{k}" for k in CHECKPOINTS),
    "ms_per_session",
)
TABLE_HEADS = (
    "solved",
    "median 1st hit",
    "p90 1st hit",
    "mean 1st hit",
    *(f"d@{k} [m]" for k in CHECKPOINTS),
    "ms / session",
)


def markdown_table(rows: Sequence[Mapping[str, Any]], descriptions: Mapping[str, str]) -> str:
    """GitHub Markdown, one block per task, one line per learner."""
    lines = []
    for task in dict.fromkeys(r["task"] for r in rows):
        title = f"**{task}**" + (f": {descriptions[task]}" if descriptions.get(task) else "")
        lines += [title, "", "| learner | " + " | ".join(TABLE_HEADS) + " |"]
        lines.append("|---|" + "---:|" * len(TABLE_HEADS))
        for r in rows:
            if r["task"] == task:
                cells = [format_cell(r[k], k) for k in TABLE_KEYS]
                lines.append(f"| {r['learner']} | " + " | ".join(cells) + " |")
        lines.append("")
    return "\n".join(lines)


def summary_markdown(rows: Sequence[Mapping[str, Any]]) -> str:
    """One table, tasks down and learners across: mean first hit (solved %) of each cell."""
    learners = list(dict.fromkeys(r["learner"] for r in rows))
    tasks = list(dict.fromkeys(r["task"] for r in rows))
    cell = {(r["task"], r["learner"]): r for r in rows}
    lines = ["| task | " + " | ".join(learners) + " |", "|---|" + "---:|" * len(learners)]
    for task in tasks:
        values = []
        for learner in learners:
            r = cell.get((task, learner))
            values.append(
                "" if r is None else f"{r['mean_first_hit']:.2f} ({100 * r['solved']:.1f}%)"
            )
        lines.append(f"| {task} | " + " | ".join(values) + " |")
    return "\n".join(lines) + "\n"


def write_tables(
    rows: Sequence[Mapping[str, Any]],
    out: Path,
    stem: str,
    descriptions: Mapping[str, str],
    extra: Mapping[str, Any] | None = None,
) -> list[Path]:
    """``STEM.csv``, ``STEM.json`` and ``STEM.md`` in ``out``; ``extra`` goes into the JSON."""
    paths = [out / f"{stem}.csv", out / f"{stem}.json", out / f"{stem}.md"]
    with atomic_write(paths[0]) as handle:
        writer = csv.writer(handle)
        writer.writerow([*COLUMNS, "safeguards"])
        for r in rows:
            values = [
                "" if r[c] is None else repr(r[c]) if isinstance(r[c], float) else r[c]
                for c in COLUMNS
            ]
            safeguards = ";".join(f"{k}={v}" for k, v in sorted(r["safeguards"].items()))
            writer.writerow([*values, safeguards])
    write_json(paths[1], {**(extra or {}), "rows": list(rows)})
    with atomic_write(paths[2]) as handle:
        handle.write("Mean first hit (solved within the budget):\n\n" + summary_markdown(rows))
        handle.write("\n" + markdown_table(rows, descriptions))
    return paths


def nsweep_summary(cells: Sequence[Cell]) -> dict[str, Any]:
    """The N-study per noise × drag cell: each N's row and the winning N.

    The winner of a cell has the lowest mean first-hit trial (unsolved sessions count as the
    budget + 1); ties go to the smaller N.
    """
    grouped: dict[tuple[bool, float], dict[int, dict[str, Any]]] = {}
    for cell in cells:
        first = cell.sessions[0]
        drag = first["preset"] != "paper"
        noise = float(first["task_options"].get("observation_std", 0.0))
        n_best = int(first["learner_options"]["n_best"])
        row = cell_row(cell)
        row.pop("curve")
        grouped.setdefault((drag, noise), {})[n_best] = row
    ns = sorted({n for by_n in grouped.values() for n in by_n})
    out_cells = []
    for (drag, noise), by_n in sorted(grouped.items()):
        winner = min(by_n, key=lambda n: (by_n[n]["mean_first_hit"], n))
        out_cells.append(
            {"noise": noise, "drag": drag, "by_n": {str(n): by_n[n] for n in ns}, "winner": winner}
        )
    sessions = cells[0].truth.shape[0] if cells else 0
    return {"n_values": ns, "sessions": sessions, "cells": out_cells}


def nsweep_markdown(summary: Mapping[str, Any]) -> str:
    """One row per noise × drag cell: mean first hit (solved %) per N, and the winning N."""
    ns = summary["n_values"]
    head = [
        "drag",
        "obs noise",
        *(f"N = {n}" for n in ns),
        "best N",
        f"final d, N={ns[0]} / N={ns[-1]} [m]",
    ]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for cell in summary["cells"]:
        by_n = cell["by_n"]
        values = [
            f"{by_n[str(n)]['mean_first_hit']:.2f} ({100 * by_n[str(n)]['solved']:.0f}%)"
            for n in ns
        ]
        final = f"{by_n[str(ns[0])]['mean_d_final']:.4f} / {by_n[str(ns[-1])]['mean_d_final']:.4f}"
        lines.append(
            f"| {'on' if cell['drag'] else 'off'} | {100 * cell['noise']:g} cm | "
            + " | ".join(values)
            + f" | **{cell['winner']}** | {final} |"
        )
    return "\n".join(lines) + "\n"
