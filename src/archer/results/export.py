"""Files archer writes for people and other tools: trials as CSV, summaries as JSON.

Every file is written through :func:`atomic_write`: to a temporary name in the same folder,
flushed to disk, then moved into place (``os.replace``), so a crash never leaves a half-written
file under the final name and an existing file is replaced only by a complete one. It never
replaces an SQLite file (a results store or a session journal), and every export refuses an
output that is its own input (:func:`refuse_same_file`, links resolved).

One CSV convention for every export (a results store, a session journal, ``trials.csv`` of the
reproduction): one row per trial, the cell's columns first (if any), then ``session``,
``trial``, ``theta_1 … theta_d``, ``feedback_1 … feedback_m``, ``distance``, ``true_distance``,
``reached``, ``events`` and any extra columns. Floats are written exactly (``repr``); a failed
trial has empty feedback and distance cells, an unknown true distance an empty cell.
"""

from __future__ import annotations

import csv
import json
import os
from collections.abc import Iterable, Iterator, Mapping, Sequence
from contextlib import contextmanager
from pathlib import Path
from typing import IO, Any

from archer.results.store import SQLITE_MAGIC, ResultsStore, StoreError, TrialRow


@contextmanager
def atomic_write(path: str | Path) -> Iterator[IO[str]]:
    """Open ``path`` for writing text through a temporary file that replaces it on success.

    Raises:
        OSError: naming ``path`` (not the temporary file) when it cannot be written.
    """
    with _atomic(Path(path), "w") as handle:
        yield handle


def atomic_write_bytes(path: str | Path, data: bytes) -> None:
    """Write ``data`` to ``path`` as :func:`atomic_write` writes text (an image, a figure)."""
    with _atomic(Path(path), "wb") as handle:
        handle.write(data)


@contextmanager
def _atomic(path: Path, mode: str) -> Iterator[Any]:
    refuse_database(path)
    tmp = path.with_name(f".{path.name}.tmp-{os.getpid()}")
    try:
        handle = (
            open(tmp, mode, newline="", encoding="utf-8") if "b" not in mode else open(tmp, mode)
        )
    except OSError as exc:
        raise OSError(f"cannot write {str(path)!r}: {exc.strerror or exc}") from exc
    try:
        with handle:
            yield handle
            handle.flush()
            os.fsync(handle.fileno())
        os.replace(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise


def refuse_database(path: Path) -> None:
    """Refuse to replace an SQLite file (a results store, a session journal) by a text file."""
    try:
        with open(path, "rb") as handle:
            head = handle.read(len(SQLITE_MAGIC))
    except OSError:  # missing or unreadable: nothing to protect, or the write names the error
        return
    if head == SQLITE_MAGIC:
        raise StoreError(
            f"refusing to write {str(path)!r}: it is an SQLite database (an archer store or "
            "journal?); choose another file name"
        )


def check_output(path: str | Path) -> None:
    """Refuse, before any work, an output that :func:`atomic_write` could not write.

    Raises:
        StoreError: ``path`` is an SQLite database (see :func:`refuse_database`).
        OSError: ``path`` is a folder, or its folder does not exist (naming ``path``).
    """
    path = Path(path)
    refuse_database(path)
    if path.is_dir():
        raise IsADirectoryError(f"cannot write {str(path)!r}: it is a folder")
    if not path.parent.is_dir():
        raise FileNotFoundError(f"cannot write {str(path)!r}: no folder {str(path.parent)!r}")


def trial_header(d: int, m: int, cells: Sequence[str] = (), extra: Sequence[str] = ()) -> list[str]:
    """The CSV header of the one convention (module docstring)."""
    return [
        *cells,
        "session",
        "trial",
        *(f"theta_{i + 1}" for i in range(d)),
        *(f"feedback_{i + 1}" for i in range(m)),
        "distance",
        "true_distance",
        "reached",
        "events",
        *extra,
    ]


def trial_cells(row: TrialRow, m: int) -> list[Any]:
    """The CSV cells of one trial after the cell columns (module docstring)."""
    feedback = [""] * m if row.feedback is None else [repr(float(x)) for x in row.feedback]
    return [
        row.session,
        row.trial,
        *(repr(float(x)) for x in row.theta),
        *feedback,
        "" if row.distance is None else repr(float(row.distance)),
        "" if row.true_distance is None else repr(float(row.true_distance)),
        int(row.reached),
        ";".join(row.events),
    ]


def write_trials_csv(
    path: str | Path,
    rows: Iterable[tuple[Sequence[Any], TrialRow, Sequence[Any]]],
    d: int,
    m: int,
    cells: Sequence[str] = (),
    extra: Sequence[str] = (),
) -> int:
    """Write ``(cell values, trial, extra values)`` rows in the one convention; return the count."""
    count = 0
    with atomic_write(path) as handle:
        writer = csv.writer(handle)
        writer.writerow(trial_header(d, m, cells, extra))
        for cell_values, row, extra_values in rows:
            writer.writerow([*cell_values, *trial_cells(row, m), *extra_values])
            count += 1
    return count


def read_trials_csv(path: str | Path) -> list[dict[str, Any]]:
    """Read a CSV of the one convention back: one dict per row, θ and feedback as float tuples."""
    with open(path, newline="", encoding="utf-8") as handle:
        reader = csv.reader(handle)
        header = next(reader)
        theta_cols = [i for i, h in enumerate(header) if h.startswith("theta_")]
        fb_cols = [i for i, h in enumerate(header) if h.startswith("feedback_")]
        out = []
        for values in reader:
            row: dict[str, Any] = {
                h: v
                for h, v in zip(header, values, strict=True)
                if not h.startswith(("theta_", "feedback_"))
            }
            row["theta"] = tuple(float(values[i]) for i in theta_cols)
            fb = [values[i] for i in fb_cols]
            row["feedback"] = None if any(v == "" for v in fb) else tuple(map(float, fb))
            for key in ("distance", "true_distance"):
                row[key] = None if row[key] == "" else float(row[key])
            row["trial"] = int(row["trial"])
            row["reached"] = row["reached"] == "1"
            out.append(row)
    return out


def write_json(path: str | Path, data: Mapping[str, Any]) -> None:
    """Write ``data`` as indented JSON, atomically."""
    with atomic_write(path) as handle:
        json.dump(data, handle, indent=2)
        handle.write("\n")


def read_json(path: str | Path) -> dict[str, Any]:
    """Read a JSON file written by :func:`write_json`."""
    with open(path, encoding="utf-8") as handle:
        data: dict[str, Any] = json.load(handle)
    return data


def refuse_same_file(output: str | Path, source: str | Path) -> None:
    """Refuse to write ``output`` over ``source`` (links resolved): it would destroy the input."""
    out, src = Path(output), Path(source)
    if out.resolve() == src.resolve() or (out.exists() and src.exists() and out.samefile(src)):
        raise StoreError(f"refusing to write {str(out)!r}: it is the input {str(src)!r}")


def export_store_csv(store: ResultsStore, path: str | Path) -> int:
    """Every trial of a results store as CSV, with the cell columns learner, learner_options,
    task, task_options and seed_index first; returns the row count."""
    refuse_same_file(path, store.path)
    sessions = {s["session"]: s for s in store.sessions()}
    first = next(store.trials(), None)
    d = 0 if first is None else len(first.theta)
    m = 0
    for row in store.trials():
        if row.feedback is not None:
            m = len(row.feedback)
            break
    cells = ("learner", "learner_options", "task", "task_options", "seed_index")

    def rows() -> Iterator[tuple[list[Any], TrialRow, list[Any]]]:
        for row in store.trials():
            s = sessions[row.session]
            values = [
                s["learner"],
                json.dumps(s["learner_options"], sort_keys=True),
                s["task"],
                json.dumps(s["task_options"], sort_keys=True),
                s["seed_index"],
            ]
            yield values, row, []

    return write_trials_csv(path, rows(), d, m, cells)
