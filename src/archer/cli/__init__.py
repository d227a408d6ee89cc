"""The ``archer`` command: thin wrappers that call the library.

Every command turns a bad value (``ValueError``, ``TypeError``) or a file problem (``OSError``)
into one line on stderr and exit code 1; set ``ARCHER_DEBUG=1`` to see the traceback instead.
"""

from __future__ import annotations

import os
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


def main(args: list[str] | None = None) -> None:
    """Entry point of ``archer`` and ``python -m archer``."""
    try:
        app(args=args, prog_name="archer")
    except (ValueError, TypeError, OSError) as exc:
        if os.environ.get("ARCHER_DEBUG"):
            raise
        typer.echo(f"archer: error: {exc}", err=True)
        sys.exit(1)
