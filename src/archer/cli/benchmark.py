"""``archer benchmark`` and ``archer n-sweep``: the shipped studies run by the one engine."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import typer
from rich.console import Console
from rich.markup import escape
from rich.table import Table

from archer.cli._common import OneLineErrors, check_counts, ensure_writable_dir, machine, run_study

QUICK_SESSIONS = 100
LICENCE_NOTES = {
    "dfols": 'DFO-LS is GPL-3.0-or-later, so it is an optional extra: pip install "archer[dfols]"',
}


def rows_table(rows: Sequence[Mapping[str, Any]], title: str) -> Table:
    """Cell rows (:func:`archer.reporting.metrics.cell_row`) as a rich table."""
    from archer.reporting.tables import TABLE_HEADS, TABLE_KEYS, format_cell

    table = Table(title=escape(title))
    table.add_column("task", no_wrap=True)
    table.add_column("learner", no_wrap=True)
    for head in TABLE_HEADS:
        table.add_column(head, justify="right")
    for r in rows:
        cells = [format_cell(r[k], k) for k in TABLE_KEYS]
        table.add_row(escape(r["task"]), escape(r["learner"]), *cells)
    table.caption = "first hit and distance: the noise-free outcome of the commanded θ"
    return table


def print_rows(rows: Sequence[Mapping[str, Any]], title: str) -> None:
    """Print :func:`rows_table` on a console wide enough for its longest labels."""
    labels = max((len(r["task"]) + len(r["learner"]) for r in rows), default=20)
    Console(width=max(Console().width, labels + 150)).print(rows_table(rows, title))


def register(app: typer.Typer) -> None:
    """Add ``benchmark`` and ``n-sweep`` to ``app``."""

    @app.command(cls=OneLineErrors)
    def benchmark(
        sessions: int = typer.Option(1000, help="Sessions per task × learner."),
        quick: bool = typer.Option(False, "--quick", help=f"{QUICK_SESSIONS} sessions."),
        out: Path | None = typer.Option(
            None, "--out", help="Output folder [default: archer-benchmark, or -quick]."
        ),
        trials: int = typer.Option(60, help="Trials per session."),
        seed: int = typer.Option(0, help="Root seed of every session."),
        jobs: int = typer.Option(-1, "--jobs", "-j", help="Workers (-1: all cores)."),
        task: list[str] = typer.Option(None, "--task", help="Only this task (repeatable)."),
        learner: list[str] = typer.Option(
            None, "--learner", help="Only this learner (repeatable)."
        ),
    ) -> None:
        """Every learner on every archery scenario with the same seeds: tables and curves."""
        from archer.reporting.figures import plot_task_curves
        from archer.reporting.metrics import CLIP, cell_row, load_cells
        from archer.reporting.tables import write_tables
        from archer.results.store import open_results
        from archer.studies import load_study, select
        from archer.tasks.presets import task_preset

        count = QUICK_SESSIONS if quick else sessions
        check_counts(sessions=count, trials=trials, seed=seed)
        config = select(load_study("benchmark"), learners=learner or (), tasks=task or ())
        config.update(seeds=count, trials=trials, root_seed=seed)
        folder = out or Path("archer-benchmark-quick" if quick else "archer-benchmark")
        ensure_writable_dir(folder)
        store = folder / "benchmark.sqlite"
        run_study(config, store, jobs=jobs)
        with open_results(store) as db:
            cells = load_cells(db)
        rows = [cell_row(c) for c in cells]
        descriptions = {t["preset"]: task_preset(t["preset"]).description for t in config["tasks"]}
        paths = write_tables(
            rows, folder, "benchmark", descriptions, {"config": config, "machine": machine()}
        )
        for name in descriptions:
            mine = [r for r in rows if r["task"] == name]
            if mine:
                path = folder / f"curves_{name}.png"
                title = f"{name}: {descriptions[name]} ({mine[0]['sessions']} sessions)"
                plot_task_curves(mine, path, title, cells[0].success_radius, CLIP)
                paths.append(path)
        print_rows(rows, f"benchmark: {store}")
        for name in sorted({r["learner"] for r in rows} & set(LICENCE_NOTES)):
            typer.echo(f"{name}: {LICENCE_NOTES[name]}")
        typer.echo(f"wrote {folder}/: benchmark.sqlite " + " ".join(p.name for p in paths))

    @app.command("n-sweep", cls=OneLineErrors)
    def n_sweep(
        sessions: int = typer.Option(300, help="Sessions per N × noise × drag cell."),
        out: Path = typer.Option(Path("archer-nsweep"), "--out", help="Output folder."),
        trials: int = typer.Option(60, help="Trials per session."),
        seed: int = typer.Option(0, help="Root seed of every session."),
        jobs: int = typer.Option(-1, "--jobs", "-j", help="Workers (-1: all cores)."),
    ) -> None:
        """The paper's open question: ARCHER's N × observation noise × drag, and which N wins."""
        from archer.reporting.figures import plot_nsweep
        from archer.reporting.metrics import load_cells
        from archer.reporting.tables import nsweep_markdown, nsweep_summary
        from archer.results.export import atomic_write, write_json
        from archer.results.store import open_results
        from archer.studies import load_study

        check_counts(sessions=sessions, trials=trials, seed=seed)
        config = load_study("nsweep")
        config.update(seeds=sessions, trials=trials, root_seed=seed)
        ensure_writable_dir(out)
        store = out / "nsweep.sqlite"
        run_study(config, store, jobs=jobs)
        with open_results(store) as db:
            summary = nsweep_summary(load_cells(db))
        summary["machine"] = machine()
        write_json(out / "nsweep.json", summary)
        with atomic_write(out / "nsweep.md") as handle:
            handle.write(nsweep_markdown(summary))
        plot_nsweep(summary, out / "nsweep.png")
        typer.echo(nsweep_markdown(summary))
        typer.echo(f"wrote {out}/: nsweep.sqlite nsweep.json nsweep.md nsweep.png")
