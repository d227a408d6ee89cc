"""Small helpers shared by the CLI commands."""

from __future__ import annotations

import os
import tempfile
from pathlib import Path

from rich.console import Console
from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn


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
