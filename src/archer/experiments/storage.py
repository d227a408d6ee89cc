"""Writing and reading session results: trials as CSV, summaries as JSON.

Files are written to a temporary name and moved into place (``os.replace``), so a crash never
leaves a half-written file under the final name.
"""

from __future__ import annotations

import csv
import json
import os
from collections.abc import Iterator, Mapping, Sequence
from contextlib import contextmanager
from pathlib import Path
from typing import IO, Any

import numpy as np

from archer._validation import Array
from archer.experiments.session import SessionResult


@contextmanager
def atomic_write(path: Path) -> Iterator[IO[str]]:
    """Open ``path`` for writing through a temporary file that replaces it on success."""
    tmp = path.with_name(f".{path.name}.tmp")
    with open(tmp, "w", newline="", encoding="utf-8") as handle:
        yield handle
        handle.flush()
        os.fsync(handle.fileno())
    os.replace(tmp, path)


def write_trials_csv(path: Path, results: Mapping[str, Sequence[SessionResult]]) -> None:
    """One row per trial: learner, session, trial (1-based), θ, feedback, distance, reached,
    and the safeguards (``;``-separated) that fired while the learner proposed that trial."""
    first = next(iter(results.values()))[0]
    d, m = first.thetas.shape[1], first.feedback.shape[1]
    header = ["learner", "session", "trial"]
    header += [f"theta_{i + 1}" for i in range(d)] + [f"feedback_{i + 1}" for i in range(m)]
    header += ["distance", "reached", "safeguards"]
    with atomic_write(path) as handle:
        writer = csv.writer(handle)
        writer.writerow(header)
        for name, sessions in results.items():
            for s, result in enumerate(sessions):
                for t in range(result.n_trials):
                    writer.writerow(
                        [name, s, t + 1]
                        + [repr(float(x)) for x in result.thetas[t]]
                        + [repr(float(x)) for x in result.feedback[t]]
                        + [repr(float(result.distances[t])), int(result.reached[t])]
                        + [";".join(result.events[t]) if result.events else ""]
                    )


def read_trials_csv(path: Path) -> dict[str, dict[str, Array]]:
    """Read :func:`write_trials_csv` output back.

    Returns, per learner, arrays indexed ``[session, trial]``: ``thetas`` (S, T, d),
    ``feedback`` (S, T, m), ``distances`` (S, T) and ``reached`` (S, T). Every session of a
    learner must have the same number of trials.
    """
    rows: dict[str, dict[int, list[list[str]]]] = {}
    with open(path, newline="", encoding="utf-8") as handle:
        reader = csv.reader(handle)
        header = next(reader)
        d = sum(h.startswith("theta_") for h in header)
        m = sum(h.startswith("feedback_") for h in header)
        for row in reader:
            rows.setdefault(row[0], {}).setdefault(int(row[1]), []).append(row)
    out: dict[str, dict[str, Array]] = {}
    for name, sessions in rows.items():
        table = np.array(
            [[[float(x) for x in r[3 : 5 + d + m]] for r in sessions[s]] for s in sorted(sessions)],
            dtype=float,
        )
        out[name] = {
            "thetas": table[..., :d],
            "feedback": table[..., d : d + m],
            "distances": table[..., d + m],
            "reached": table[..., d + m + 1].astype(bool),
        }
    return out


def write_json(path: Path, data: Mapping[str, Any]) -> None:
    """Write ``data`` as indented JSON, atomically."""
    with atomic_write(path) as handle:
        json.dump(data, handle, indent=2)
        handle.write("\n")


def read_json(path: Path) -> dict[str, Any]:
    """Read a JSON file written by :func:`write_json`."""
    with open(path, encoding="utf-8") as handle:
        data: dict[str, Any] = json.load(handle)
    return data
