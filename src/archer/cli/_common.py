"""Small helpers shared by the CLI commands."""

from __future__ import annotations

import os
import platform
import tempfile
from contextlib import nullcontext
from pathlib import Path
from typing import TYPE_CHECKING, Any

import typer
from rich.console import Console
from rich.markup import escape
from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn
from typer.core import TyperCommand

if TYPE_CHECKING:
    from archer.runs.sweep import SweepOutcome


class OneLineErrors(TyperCommand):
    """Report a usage error (missing value, extra argument) as one line, like any bad value.

    The error class is matched by name: recent typer vendors its own copy of click.
    """

    def parse_args(self, ctx: Any, args: list[str]) -> list[str]:
        try:
            return super().parse_args(ctx, args)
        except Exception as exc:
            if not any(c.__name__ == "UsageError" for c in type(exc).__mro__):
                raise
            raise ValueError(f"{ctx.command_path}: {exc.format_message()}") from None  # type: ignore[attr-defined]


def ensure_writable_dir(path: Path) -> None:
    """Create ``path`` if needed and check that a file can be written in it, before any work.

    Raises:
        OSError: naming the folder, when it cannot be created or written.
    """
    try:
        path.mkdir(parents=True, exist_ok=True)
        with tempfile.NamedTemporaryFile(dir=path, prefix=".archer-write-test-"):
            pass
    except OSError as exc:
        raise OSError(
            f"cannot write to output folder {str(path)!r}: {exc.strerror or exc}"
        ) from exc
    if not os.access(path, os.W_OK):
        raise OSError(f"cannot write to output folder {str(path)!r}: permission denied")


def session_progress(label: str = "sessions", *, disable: bool = False) -> Progress:
    """The progress bar of the long-running commands, on stderr, gone when it finishes."""
    return Progress(
        TextColumn(label),
        BarColumn(),
        MofNCompleteColumn(),
        TimeElapsedColumn(),
        console=Console(stderr=True),
        transient=True,
        disable=disable,
    )


def run_study(
    config: dict[str, Any],
    store: Path,
    *,
    jobs: int = -1,
    resume: bool = True,
    quiet: bool = False,
    backend: str | None = None,
    dask_scheduler: str | None = None,
) -> SweepOutcome:
    """Validate ``config``, run what ``store`` lacks with a progress bar, and say what was done.

    ``jobs=1`` runs in this process (no worker start-up); otherwise local cores through loky,
    or Dask when a scheduler is given.
    """
    from archer.runs.grid import parse_config
    from archer.runs.sweep import sweep

    planning = nullcontext() if quiet else Console(stderr=True).status("planning the grid")
    with planning:
        cfg = parse_config(config, source=f"study {config.get('name')!r}")
    if backend is None:
        backend = "dask" if dask_scheduler is not None else "sequential" if jobs == 1 else "loky"
    with session_progress(f"{escape(cfg.name)}", disable=quiet) as bar:
        job = bar.add_task("sessions", total=None)
        outcome = sweep(
            cfg,
            store,
            resume=resume,
            n_jobs=jobs,
            backend=backend,
            dask_scheduler=dask_scheduler,
            progress=lambda done, total: bar.update(job, completed=done, total=total),
        )
    for name, extra in outcome.unavailable.items():
        typer.echo(f'skipped {name}: its package is not installed (pip install "archer[{extra}]")')
    return outcome


def machine() -> str:
    """The machine the numbers come from, for the reports."""
    return f"{platform.machine()}, {os.cpu_count()} cores, {platform.system()}"


def check_counts(*, sessions: int, trials: int, seed: int) -> None:
    """The size options of the study commands, checked before anything is created."""
    from archer._validation import at_least

    at_least(sessions, 1, "--sessions")
    at_least(trials, 1, "--trials")
    at_least(seed, 0, "--seed")
