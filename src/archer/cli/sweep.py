"""``archer sweep``, ``archer report`` and ``archer export``: sweeps and their results store."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import typer
from rich.console import Console
from rich.markup import escape
from rich.table import Table

from archer.cli._common import session_progress


def report_table(rows: list[dict[str, Any]], title: str) -> Table:
    """The summary rows of :func:`archer.reporting.sweeps.summary_rows` as a rich table."""
    table = Table(title=escape(title))
    columns = ("learner", "task", "sessions", "solved", "median 1st hit", "p90 1st hit")
    for column in (*columns, "median best d", "tie-breaks"):
        if column in ("learner", "task"):
            table.add_column(column, overflow="fold")
        else:
            table.add_column(column, justify="right")
    for r in rows:
        table.add_row(
            escape(r["learner"]),
            escape(r["task"]),
            str(r["sessions"]),
            f"{100 * r['solved_fraction']:.0f}%",
            _fmt(r["median_first_hit"]),
            _fmt(r["p90_first_hit"]),
            f"{r['median_final_best']:.2e} m",
            str(r["tie_breaks"]),
        )
    table.caption = "first hit and distance: noise-free outcome of the commanded θ"
    return table


def _fmt(value: float | None) -> str:
    return "never" if value is None else f"{value:g}"


def register(app: typer.Typer) -> None:
    """Add the ``sweep``, ``report`` and ``export`` commands to ``app``."""

    @app.command("sweep")
    def sweep_command(
        config: Path = typer.Argument(..., help="The sweep's TOML config."),
        store: Path | None = typer.Option(
            None, "--store", help="Results file (default archer-results/NAME.sqlite)."
        ),
        resume: bool = typer.Option(False, "--resume", help="Finish a partly written store."),
        jobs: int = typer.Option(-1, "--jobs", "-j", help="Workers (-1: one per core)."),
        backend: str = typer.Option("loky", help="loky (local cores), sequential or dask."),
        dask_scheduler: str | None = typer.Option(
            None, "--dask-scheduler", help="Dask scheduler address (implies --backend dask)."
        ),
        csv: Path | None = typer.Option(None, "--csv", help="Also export every trial as CSV."),
        quiet: bool = typer.Option(False, "--quiet", "-q", help="No progress bar."),
    ) -> None:
        """Run every session of a sweep's grid that its store does not hold yet."""
        from archer.experiments.config import load_config
        from archer.experiments.store import SweepStore
        from archer.experiments.sweep import sweep

        cfg = load_config(config)
        if dask_scheduler is not None:
            backend = "dask"
        with session_progress(f"sweep {escape(cfg.name)}", disable=quiet) as bar:
            job = bar.add_task("sessions", total=None)

            def advance(done: int, total: int) -> None:
                bar.update(job, completed=done, total=total)

            outcome = sweep(
                cfg,
                store,
                resume=resume,
                n_jobs=jobs,
                backend=backend,
                dask_scheduler=dask_scheduler,
                progress=advance,
            )
        if outcome.ran == 0:
            typer.echo(f"nothing to do: {outcome.store} holds all {outcome.total} sessions")
        else:
            typer.echo(
                f"ran {outcome.ran} sessions ({outcome.skipped} already stored, "
                f"{outcome.total} in the grid) into {outcome.store}"
            )
        if csv is not None:
            with SweepStore(outcome.store, readonly=True) as db:
                rows = db.export_csv(csv)
            typer.echo(f"wrote {rows} trials to {csv}")

    @app.command("report")
    def report_command(
        store: Path = typer.Argument(..., help="A sweep's results file."),
        figure: Path | None = typer.Option(
            None, "--figure", help="Learning-curve PNG (default: STORE with .png)."
        ),
    ) -> None:
        """Print a sweep's summary table and draw its learning curves, from the store only."""
        from archer.experiments.store import SweepStore
        from archer.reporting.sweeps import load_cells, plot_sweep_curves, summary_rows

        with SweepStore(store, readonly=True) as db:
            name = db.meta().get("name", store.stem)
            cells = load_cells(db)
        out = figure or store.with_suffix(".png")
        plot_sweep_curves(cells, out, title=f"sweep {name}")
        Console(width=max(Console().width, 150)).print(
            report_table(summary_rows(cells), f"sweep {name}: {store}")
        )
        typer.echo(f"wrote {out}")

    @app.command("export")
    def export_command(
        store: Path = typer.Argument(..., help="A sweep's results file."),
        csv: Path = typer.Argument(..., help="The CSV file to write (one row per trial)."),
    ) -> None:
        """Export every stored trial of a sweep as CSV."""
        from archer.experiments.store import SweepStore

        with SweepStore(store, readonly=True) as db:
            rows = db.export_csv(csv)
        typer.echo(f"wrote {rows} trials to {csv}")
