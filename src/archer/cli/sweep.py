"""``archer sweep``, ``archer report`` and ``archer export``: any study, and any results store."""

from __future__ import annotations

from pathlib import Path

import typer

from archer.cli._common import OneLineErrors, run_study


def register(app: typer.Typer) -> None:
    """Add the ``sweep``, ``report`` and ``export`` commands to ``app``."""

    @app.command("sweep", cls=OneLineErrors)
    def sweep_command(
        config: Path = typer.Argument(..., help="The study's TOML config."),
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
        """Run every session of a study's grid that its store does not hold yet."""
        from archer.results.export import export_store_csv, refuse_same_file
        from archer.results.store import open_results
        from archer.runs.grid import read_config
        from archer.runs.sweep import default_store

        data = read_config(config)
        path = store if store is not None else default_store(data["name"])
        if csv is not None:
            refuse_same_file(csv, path)
            refuse_same_file(csv, config)
        outcome = run_study(
            data,
            path,
            jobs=jobs,
            resume=resume,
            quiet=quiet,
            backend="dask" if dask_scheduler is not None else backend,
            dask_scheduler=dask_scheduler,
        )
        if outcome.ran == 0:
            typer.echo(f"nothing to do: {outcome.store} holds all {outcome.total} sessions")
        else:
            typer.echo(
                f"ran {outcome.ran} sessions ({outcome.skipped} already stored, "
                f"{outcome.total} in the grid) into {outcome.store}"
            )
        if csv is not None:
            with open_results(outcome.store) as db:
                rows = export_store_csv(db, csv)
            typer.echo(f"wrote {rows} trials to {csv}")

    @app.command("report", cls=OneLineErrors)
    def report_command(
        store: Path = typer.Argument(..., help="A results store (of any archer command)."),
        figure: Path | None = typer.Option(
            None, "--figure", help="Learning-curve PNG (default: STORE with .png)."
        ),
    ) -> None:
        """Print a store's summary table and draw its learning curves, from the store only."""
        from archer.cli.benchmark import print_rows
        from archer.reporting.figures import plot_best_so_far
        from archer.reporting.metrics import cell_row, load_cells
        from archer.results.export import refuse_same_file
        from archer.results.store import open_results

        out = figure or store.with_suffix(".png")
        refuse_same_file(out, store)
        with open_results(store) as db:
            name = db.meta().get("name", store.stem)
            cells = load_cells(db)
        curves = [(f"{c.learner} · {c.task}", c.best_so_far, c.success_radius) for c in cells]
        plot_best_so_far(curves, out, title=f"{name}")
        rows = [cell_row(c) for c in cells]
        print_rows(rows, f"{name}: {store}")
        typer.echo(f"wrote {out}")

    @app.command("export", cls=OneLineErrors)
    def export_command(
        store: Path = typer.Argument(..., help="A results store (of any archer command)."),
        csv: Path = typer.Argument(..., help="The CSV file to write (one row per trial)."),
    ) -> None:
        """Export every stored trial as CSV (one row per trial)."""
        from archer.results.export import export_store_csv
        from archer.results.store import open_results

        with open_results(store) as db:
            rows = export_store_csv(db, csv)
        typer.echo(f"wrote {rows} trials to {csv}")
