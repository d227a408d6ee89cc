"""``archer session ...``: run ARCHER one real trial at a time from a terminal.

A session NAME lives in the journal file ``NAME.archer.db`` inside ``--dir`` (default
``$ARCHER_HOME``, else the current folder); NAME may also be a path. Every command reads the
journal afresh, so any command can be re-run after a crash and continues where it stopped.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np
import typer
from rich.console import Console
from rich.table import Table

from archer._validation import short
from archer.cli._common import OneLineErrors
from archer.learners.registry import learner_names
from archer.results.journal import Session, session_path

session_app = typer.Typer(
    name="session",
    help="In-the-loop sessions: every trial is journaled before the next θ is shown.",
    no_args_is_help=True,
)
_command = session_app.command

_OPTION = typer.Option(
    None, "--option", help="A learner hyper-parameter KEY=VALUE, e.g. n_best=4 (repeatable)."
)
_CSV = typer.Option(..., "--csv", help="CSV file to write (one row per trial).")
_DIR = typer.Option(
    None, "--dir", help="Folder of the session journals [default: $ARCHER_HOME or .]"
)


def register(app: typer.Typer) -> None:
    """Add ``archer session ...`` to the root command."""
    app.add_typer(session_app, name="session")


def _open(name: str, directory: Path | None) -> Session:
    return Session.open(session_path(name, directory))


def _numbers(text: str, option: str) -> list[float]:
    """Parse ``"4,0.3,2.2"`` (commas or spaces) into finite floats, naming the option."""
    parts = [p for p in text.replace(",", " ").split() if p]
    values = []
    for part in parts:
        try:
            values.append(float(part))
        except ValueError:
            raise ValueError(f"{option} must be numbers, got {part!r} in {short(text)}") from None
    bad = [v for v in values if not math.isfinite(v)]
    if bad:
        raise ValueError(f"{option} must be finite numbers, got {bad[0]} in {short(text)}")
    if not values:
        raise ValueError(f"{option} must have at least one number, got {text!r}")
    return values


def _option(text: str) -> tuple[str, str]:
    """Split ``KEY=VALUE``; the learner's typed parser (:mod:`archer.learners.options`) converts
    VALUE by the field's type."""
    key, sep, value = text.partition("=")
    if not sep or not key.strip():
        raise ValueError(f"--option must be KEY=VALUE, got {text!r}")
    return key.strip(), value.strip()


def _fmt(values: Any) -> str:
    return "(" + ", ".join(f"{v:.6g}" for v in np.asarray(values, dtype=float)) + ")"


def _show_next(session: Session, theta: Any) -> None:
    typer.echo(f"trial {session.pending_trial}: theta = {_fmt(theta)}")


@_command(cls=OneLineErrors)
def start(
    name: str = typer.Argument(
        ..., metavar="NAME", help="Session name (or path); the journal is NAME.archer.db."
    ),
    learner: str = typer.Option(
        "robust_archer",
        "--learner",
        help="A learner of the registry: " + ", ".join(learner_names()) + ".",
    ),
    theta0: str | None = typer.Option(
        None, "--theta0", help="Start parameters, e.g. '4,0.3,2.2' [default: the archery θ₀]."
    ),
    prior: str | None = typer.Option(
        None,
        "--from",
        metavar="OLD",
        help="Start from the recorded trials of session OLD (marked as prior; θ₀ defaults to "
        "the one closest to the target).",
    ),
    dim: int = typer.Option(3, "--dim", help="Number of parameters in θ (3 for a bow)."),
    target: str | None = typer.Option(None, "--target", help="Desired hit 'X,Y' [default: 0,0]."),
    seed: int | None = typer.Option(None, "--seed", help="Seed [default: fresh, stored]."),
    option: list[str] | None = _OPTION,
    directory: Path | None = _DIR,
) -> None:
    """Create a session and print the first θ to execute."""
    if dim < 1:
        raise ValueError(f"--dim must be at least 1, got {dim}")
    if theta0 is None and dim != 3 and prior is None:
        raise ValueError(f"--theta0 is required when --dim is {dim} (the default θ₀ has 3 values)")
    start_theta = None if theta0 is None else _numbers(theta0, "--theta0")
    if start_theta is not None and len(start_theta) != dim:
        raise ValueError(
            f"--theta0 must have {dim} numbers (--dim), got {len(start_theta)}: {short(theta0)}"
        )
    goal = None if target is None else _numbers(target, "--target")
    if goal is not None and len(goal) != 2:
        raise ValueError(f"--target must be two numbers X,Y, got {len(goal)}: {target!r}")
    options: dict[str, Any] = dict(_option(text) for text in option or [])
    path = session_path(name, directory)
    old = None if prior is None else _open(prior, directory)
    try:
        with Session.create(
            path, learner=learner, theta0=start_theta, target=goal, seed=seed, prior=old, **options
        ) as s:
            typer.echo(
                f"session {name!r} created in {path} (learner {learner}, seed {s.config['seed']})"
                + (f", starting from the {s.n_prior} trials of {prior!r}" if old else "")
            )
            _show_next(s, s.next_theta())
    finally:
        if old is not None:
            old.close()


@_command(cls=OneLineErrors, context_settings={"ignore_unknown_options": True})
def retarget(
    name: str = typer.Argument(..., metavar="NAME", help="Session name (or path)."),
    target: list[str] = typer.Argument(
        ..., metavar="X Y", help="The new desired hit, metres (negative numbers welcome)."
    ),
    directory: Path | None = _DIR,
) -> None:
    """Aim at a new target from the pending trial on, keeping every trial; print its θ."""
    goal = _numbers(" ".join(target), "the new target")
    with _open(name, directory) as s:
        theta = s.retarget(goal)
        typer.echo(f"session {name!r} aimed at {_fmt(goal)}")
        _show_next(s, theta)


@_command("next", cls=OneLineErrors)
def next_theta(
    name: str = typer.Argument(..., metavar="NAME", help="Session name (or path)."),
    directory: Path | None = _DIR,
) -> None:
    """Print the θ to execute now (the same until a hit is recorded)."""
    with _open(name, directory) as s:
        _show_next(s, s.next_theta())


@_command(cls=OneLineErrors)
def record(
    name: str = typer.Argument(..., metavar="NAME", help="Session name (or path)."),
    hit: tuple[str, str] | None = typer.Option(
        None, "--hit", help="The hit X Y relative to the centre, metres."
    ),
    image: Path | None = typer.Option(
        None, "--image", help="A photo of the face with the arrow: the hit is detected in it."
    ),
    face_diameter: float = typer.Option(
        0.5, "--face-diameter", help="With --image: the face diameter, metres (the scale)."
    ),
    trial: int | None = typer.Option(
        None, "--trial", help="Refuse unless this is the pending trial."
    ),
    directory: Path | None = _DIR,
) -> None:
    """Record the hit of the pending trial (typed, or detected in a photo); print the next θ."""
    if (hit is None) == (image is None):
        raise ValueError("give the hit either as --hit X Y or as --image PATH (exactly one)")
    feedback = _hit_from_image(image, face_diameter) if image is not None else _typed_hit(hit)
    with _open(name, directory) as s:
        number = s.pending_trial if trial is None else trial
        theta = s.record(feedback, trial=number)
        done = s.trials[-1]
        typer.echo(
            f"trial {done.trial} recorded: hit {_fmt(done.feedback)}, distance {done.distance:.4g}"
        )
        _show_next(s, theta)


def _typed_hit(hit: tuple[str, str] | None) -> list[float]:
    assert hit is not None
    x, y = (_numbers(v, "--hit") for v in hit)
    if len(x) != 1 or len(y) != 1:
        raise ValueError(f"--hit must be two numbers X Y, got {' '.join(hit)!r}")
    return [x[0], y[0]]


def _hit_from_image(image: Path, face_diameter: float) -> list[float]:
    """The hit detected in ``image`` (``archer.vision``); a low-confidence hit is refused.

    Nothing is recorded unless the detector is confident: a doubtful photo is for a person to
    check (``archer vision detect PHOTO --show out.png``) and then to type with ``--hit``.
    """
    from archer.vision.detect import DetectorConfig, detect, read_image

    config = DetectorConfig(face_diameter=face_diameter)
    found = detect(read_image(image), config=config)
    if not found.reliable:
        raise ValueError(
            f"{image}: the detected hit {_fmt(found.hit)} has low confidence "
            f"({found.confidence:.2f} < {config.low_confidence}); nothing recorded. Check it with "
            f"'archer vision detect {image} --show check.png' and record it with --hit X Y"
        )
    typer.echo(f"detected in {image}: hit {_fmt(found.hit)}, confidence {found.confidence:.2f}")
    return [float(v) for v in found.hit]


@_command(cls=OneLineErrors)
def undo(
    name: str = typer.Argument(..., metavar="NAME", help="Session name (or path)."),
    trial: int | None = typer.Option(None, "--trial", help="Refuse unless this is the last trial."),
    directory: Path | None = _DIR,
) -> None:
    """Remove the last recorded trial (a mistyped hit); its θ is shown again."""
    with _open(name, directory) as s:
        removed = s.undo(trial=trial)
        typer.echo(f"trial {removed.trial} removed (hit {_fmt(removed.feedback)})")
        _show_next(s, s.next_theta())


@_command(cls=OneLineErrors)
def status(
    name: str = typer.Argument(..., metavar="NAME", help="Session name (or path)."),
    directory: Path | None = _DIR,
) -> None:
    """Show the trials so far, the current best and the pending θ."""
    with _open(name, directory) as s:
        table = Table(title=f"session {name} ({s.learner_name}, seed {s.config['seed']})")
        for column in ("trial", "theta", "hit", "distance"):
            table.add_column(column, justify="right")
        best = s.best
        for t in s.trials:
            style = "bold green" if best is not None and t.trial == best.trial else None
            number = f"{t.trial} (prior)" if t.trial <= s.n_prior else str(t.trial)
            table.add_row(number, _fmt(t.theta), _fmt(t.feedback), f"{t.distance:.4g}", style=style)
        table.add_row(str(s.pending_trial), _fmt(s.next_theta()), "pending", "", style="dim")
        console = Console()
        console.print(table)
        if best is None:
            console.print("no trial recorded yet")
        else:
            console.print(
                f"best: trial {best.trial}, theta {_fmt(best.theta)}, distance {best.distance:.4g}"
            )


@_command(cls=OneLineErrors)
def upgrade(
    name: str = typer.Argument(..., metavar="NAME", help="Session name (or path)."),
    directory: Path | None = _DIR,
) -> None:
    """Convert a journal of an older archer (format 1) to the current format."""
    from archer.results.journal import upgrade_journal

    path = session_path(name, directory)
    if not path.is_file():
        raise FileNotFoundError(f"no session journal at {path}")
    backup = upgrade_journal(path)
    with _open(name, directory) as s:
        typer.echo(f"{path} upgraded: {len(s.trials)} trials; the old file is kept as {backup}")


@_command(cls=OneLineErrors)
def export(
    name: str = typer.Argument(..., metavar="NAME", help="Session name (or path)."),
    csv: Path = _CSV,
    directory: Path | None = _DIR,
) -> None:
    """Write the recorded trials to a CSV file."""
    with _open(name, directory) as s:
        out = s.export_csv(csv)
        typer.echo(f"{len(s.trials)} trials written to {out}")
