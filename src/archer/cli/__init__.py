"""The ``archer`` command: thin wrappers that call the library.

Every command turns a bad value (``ValueError``, ``TypeError``), a file problem (``OSError``,
a damaged SQLite file), a size that does not fit in memory (``MemoryError``), a structure nested
too deeply (``RecursionError``) or an image the image library cannot handle (``cv2.error``)
into one line on stderr and exit code 1; set ``ARCHER_DEBUG=1`` to see the traceback instead.
"""

from __future__ import annotations

import os
import sqlite3
import sys

import typer

from archer import __version__

app = typer.Typer(
    name="archer",
    help="Learning to aim from multidimensional feedback (ARCHER, PoWER and peers).",
    add_completion=False,
    no_args_is_help=True,
    pretty_exceptions_enable=False,
)


def _version(value: bool) -> None:
    if value:
        typer.echo(f"archer {__version__}")
        raise typer.Exit()


@app.callback()
def _root(
    version: bool = typer.Option(
        False, "--version", callback=_version, is_eager=True, help="Print the version and exit."
    ),
) -> None:
    """Learning to aim from multidimensional feedback."""


from archer.cli import benchmark, reproduce, session, sweep, vision  # noqa: E402

for _command in (reproduce, sweep, benchmark, session, vision):
    _command.register(app)


def _image_errors() -> tuple[type[BaseException], ...]:
    """OpenCV's error class, if OpenCV is already imported (only the vision commands use it)."""
    cv2 = sys.modules.get("cv2")
    error = getattr(cv2, "error", None)
    return (error,) if isinstance(error, type) and issubclass(error, BaseException) else ()


def one_line(exc: BaseException) -> str:
    """The message of an error the CLI reports, on one line, with the file it concerns."""
    if isinstance(exc, MemoryError):
        text = "not enough memory for this size; choose fewer sessions, seeds or trials"
    elif isinstance(exc, RecursionError):
        text = "an input is nested too deeply to read"
    elif isinstance(exc, sqlite3.Error):
        text = f"a database file cannot be read ({exc}); is it an archer store or journal?"
    elif _image_errors() and isinstance(exc, _image_errors()):
        text = f"the image library failed: {str(exc).strip().splitlines()[-1]}"
    else:
        text = str(exc) or type(exc).__name__
    name = getattr(exc, "filename", None)
    if name is not None and str(name) not in text:
        text = f"{name}: {text}"
    return " ".join(text.split())


def main(args: list[str] | None = None) -> None:
    """Entry point of ``archer`` and ``python -m archer``."""
    errors = (ValueError, TypeError, OSError, MemoryError, RecursionError, sqlite3.Error)
    try:
        app(args=args, prog_name="archer")
    except errors + _image_errors() as exc:
        if os.environ.get("ARCHER_DEBUG"):
            raise
        typer.echo(f"archer: error: {one_line(exc)}", err=True)
        sys.exit(1)
