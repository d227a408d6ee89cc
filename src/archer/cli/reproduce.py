"""``archer reproduce``: the paper's simulation experiment with its figures and summary."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import typer
from rich.console import Console
from rich.table import Table

from archer.cli._common import OneLineErrors, check_counts, ensure_writable_dir, run_study


def summary_table(summary: dict[str, Any]) -> Table:
    """The figures of ``summary.json`` as a table, next to the paper's numbers."""
    cfg = summary["config"]
    table = Table(title=f"archer reproduce: {cfg['sessions']} sessions × {cfg['trials']} trials")
    columns = (
        "learner",
        "median 1st hit",
        "p90 1st hit",
        "solved",
        "Fig. 2 (paper)",
        f"mean d @ {cfg['trials']}",
        "tie-breaks",
        "sessions stalled",
    )
    for column in columns:
        table.add_column(column, justify="left" if column == "learner" else "right")
    paper = {"power": "19", "archer": "5"}
    for name, s in summary["learners"].items():
        fig2 = f"{s['fig2_trials']}" if s["fig2_hit"] else f">{s['fig2_trials']}"
        table.add_row(
            name,
            _fmt(s["median_first_hit"]),
            _fmt(s["p90_first_hit"]),
            f"{100 * s['solved_fraction']:.0f}%",
            f"{fig2} ({paper.get(name, '-')})",
            f"{s['mean_curve'][-1]:.4f} m",
            str(s["tie_breaks"]),
            str(s["sessions_tie_break_before_hit"]),
        )
    ratio = summary["speedup_median_first_hit"]
    stalled = "sessions stalled: a tie-break was needed before the first hit"
    table.caption = (
        "ARCHER over PoWER speed-up (median first hit): "
        + (f"{ratio:.1f}×" if ratio is not None else "undefined (a median is unsolved)")
        + f"; {stalled}"
    )
    return table


def _fmt(value: float | None) -> str:
    return "never" if value is None else f"{value:g}"


def register(app: typer.Typer) -> None:
    """Add the ``reproduce`` command to ``app``."""

    @app.command(cls=OneLineErrors)
    def reproduce(
        out: Path = typer.Option(Path("archer-results"), "--out", help="Output folder."),
        sessions: int = typer.Option(40, help="Sessions per learner (paper: 40)."),
        trials: int = typer.Option(60, help="Trials per session (paper: 60)."),
        seed: int = typer.Option(0, help="Root seed of every session's random stream."),
        jobs: int = typer.Option(
            1, "--jobs", "-j", help="Workers (1: this process; -1: all cores)."
        ),
    ) -> None:
        """Reproduce the paper's simulation: fig2.png, fig3.png, trials.csv, summary.json."""
        from archer.reporting.paper import write_paper_outputs
        from archer.results.store import open_results
        from archer.studies import load_study
        from archer.tasks import ArcheryTask, make_task

        check_counts(sessions=sessions, trials=trials, seed=seed)
        config = load_study("paper")
        config.update(seeds=sessions, trials=trials, root_seed=seed)
        ensure_writable_dir(out)
        store = out / "paper.sqlite"
        run_study(config, store, jobs=jobs)
        task = make_task("paper")
        assert isinstance(task, ArcheryTask)
        geometry = {
            "distance": task.distance,
            "face_radius": task.face_radius,
            "success_radius": task.success_radius,
            "target_height": task.target_height,
        }
        with open_results(store) as db:
            summary = write_paper_outputs(db, out, task.trajectory, geometry)
        Console(width=max(Console().width, 100)).print(summary_table(summary))
        typer.echo(f"wrote {out}/: paper.sqlite fig2.png fig3.png trials.csv summary.json")
