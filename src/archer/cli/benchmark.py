"""``archer benchmark`` and ``archer n-sweep``: thin wrappers around :mod:`archer.benchmark`."""

from __future__ import annotations

import platform
from pathlib import Path
from typing import Any

import typer
from rich.console import Console
from rich.table import Table

from archer.cli._common import ensure_writable_dir, session_progress


def _machine() -> str:
    import os

    return (
        f"{platform.processor() or platform.machine()}, {os.cpu_count()} cores, {platform.system()}"
    )


def benchmark_tables(summary: dict[str, Any]) -> list[Table]:
    """One rich table per scenario."""
    from archer.benchmark.scenarios import SCENARIOS
    from archer.reporting.benchmark import CHECKPOINTS, _cell

    keys = [
        "solved",
        "median_first_hit",
        "p90_first_hit",
        "mean_first_hit",
        *(f"mean_d@{k}" for k in CHECKPOINTS),
        "wall_s",
    ]
    heads = ["solved", "median", "p90", "mean 1st", *(f"d@{k}" for k in CHECKPOINTS), "wall s"]
    tables = []
    for scenario in summary["config"]["scenarios"]:
        table = Table(title=f"{scenario}: {SCENARIOS[scenario].description}")
        table.add_column("learner")
        for head in heads:
            table.add_column(head, justify="right")
        for r in summary["rows"]:
            if r["scenario"] == scenario:
                table.add_row(r["learner"], *(_cell(r[k], k) for k in keys))
        tables.append(table)
    return tables


def register(app: typer.Typer) -> None:
    """Add ``benchmark`` and ``n-sweep`` to ``app``."""

    @app.command()
    def benchmark(
        sessions: int = typer.Option(1000, help="Sessions per scenario × learner."),
        quick: bool = typer.Option(False, "--quick", help="100 sessions (a few minutes)."),
        out: Path = typer.Option(Path("archer-benchmark"), "--out", help="Output folder."),
        trials: int = typer.Option(60, help="Trials per session."),
        seed: int = typer.Option(0, help="Root seed of every session."),
        jobs: int = typer.Option(-1, help="Parallel workers (-1: all cores)."),
        scenario: list[str] = typer.Option(
            None, "--scenario", help="Only this scenario (repeatable)."
        ),
        learner: list[str] = typer.Option(
            None, "--learner", help="Only this learner (repeatable)."
        ),
    ) -> None:
        """Every learner on every scenario with the same seeds: tables and learning curves."""
        from archer.benchmark.runner import QUICK_SESSIONS, BenchmarkConfig, run_benchmark
        from archer.reporting.benchmark import summarise, write_figures, write_tables

        options: dict[str, Any] = {
            "sessions": QUICK_SESSIONS if quick else sessions,
            "trials": trials,
            "seed": seed,
        }
        if scenario:
            options["scenarios"] = tuple(scenario)
        if learner:
            options["learners"] = tuple(learner)
        config = BenchmarkConfig(**options)
        ensure_writable_dir(out)
        with session_progress() as bar:
            job = bar.add_task("sessions", total=None)
            store = run_benchmark(
                config,
                out,
                n_jobs=jobs,
                progress=lambda d, t: bar.update(job, completed=d, total=t),
            )
        store.set_meta("machine", _machine())
        summary = summarise(store)
        store.close()
        paths = write_tables(summary, out) + write_figures(summary, out)
        wide = Console(width=max(Console().width, 110))
        for table in benchmark_tables(summary):
            wide.print(table)
        from archer.benchmark.learners import NOTES

        for name in {r["learner"] for r in summary["rows"]} & set(NOTES):
            typer.echo(f"{name}: {NOTES[name]}")
        for name, extra in summary["skipped"].items():
            typer.echo(
                f'skipped {name}: its package is not installed (pip install "archer[{extra}]")'
            )
        typer.echo(f"wrote {out}/: " + " ".join(p.name for p in paths))

    @app.command("n-sweep")
    def n_sweep(
        sessions: int = typer.Option(300, help="Sessions per N × noise × drag cell."),
        out: Path = typer.Option(Path("archer-nsweep"), "--out", help="Output folder."),
        trials: int = typer.Option(60, help="Trials per session."),
        seed: int = typer.Option(0, help="Root seed of every session."),
        jobs: int = typer.Option(-1, help="Parallel workers (-1: all cores)."),
    ) -> None:
        """The paper's open question: ARCHER's N × observation noise × drag, and which N wins."""
        from archer.benchmark.nsweep import NSweepConfig, run_nsweep, summarise_nsweep
        from archer.reporting.nsweep import nsweep_markdown, write_nsweep

        config = NSweepConfig(sessions=sessions, trials=trials, seed=seed)
        ensure_writable_dir(out)
        with session_progress() as bar:
            job = bar.add_task("sessions", total=None)
            store = run_nsweep(
                config,
                out,
                n_jobs=jobs,
                progress=lambda done, total: bar.update(job, completed=done, total=total),
            )
        summary = summarise_nsweep(store)
        store.close()
        paths = write_nsweep(summary, out)
        typer.echo(nsweep_markdown(summary))
        typer.echo(f"wrote {out}/: " + " ".join(p.name for p in paths))
