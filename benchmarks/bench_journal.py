"""The session journal as a robot that shoots all day uses it: ``record`` time and file size.

    PYTHONPATH=src python benchmarks/bench_journal.py                   # 100, 1,000, 10,000
    PYTHONPATH=src python benchmarks/bench_journal.py --sizes 100 1000  # a shorter run
    PYTHONPATH=src python benchmarks/bench_journal.py --learner archer  # one learner

For each learner (by default the published ARCHER and robust ARCHER, the default of
``Session.create`` and ``archer session start``; seed 0, the noise-free paper task) and each
size N, a journal of N − K trials is written directly (what N − K records would have written: the
journal's blocks of trials plus the pending learner state; checked against a journal of real
records at the smallest size), then K more trials are recorded through ``Session.record`` in a
fresh ``Session.open`` each, as the ``archer session record`` command does. Prints one table:
the median and the slowest of the K ``record`` calls at N, the file's size, and its bytes per
trial.
"""

from __future__ import annotations

import argparse
import statistics
import tempfile
import time
from pathlib import Path

from rich.console import Console
from rich.table import Table

from archer import ArcheryTask, Session
from archer.learners.registry import make_learner
from archer.results.journal import _new_journal, _Trials

SEED = 0


def shoot(theta: object) -> list[float]:
    """The hit of θ on the paper's noise-free archery task."""
    return ArcheryTask().evaluate(theta).feedback.tolist()  # type: ignore[arg-type]


def written(path: Path, trials: int, name: str) -> None:
    """A journal of ``trials`` recorded trials of a session of ``name``, written in one go."""
    learner = make_learner(name, [4.0, 0.3, 2.2], seed=SEED)
    config = {
        "learner": learner.name,
        "learner_class": f"{type(learner).__module__}:{type(learner).__qualname__}",
        "theta0": [4.0, 0.3, 2.2],
        "target": None,
        "seed": SEED,
        "options": learner.state_dict()["config"],
    }
    for _ in range(trials):
        theta = learner.ask()
        learner.tell(theta, shoot(theta))
    recorded = _Trials(learner.history.thetas, learner.history.feedback, None)
    state = learner.state_dict(history=False)
    _new_journal(path, config, recorded, learner.ask(), state, timeout=5.0)


def recorded(path: Path, trials: int) -> list[float]:
    """Record ``trials`` more trials, one ``Session.open`` each; the seconds of each record."""
    times = []
    for _ in range(trials):
        with Session.open(path) as s:
            theta = s.next_theta()
            start = time.perf_counter()
            s.record(shoot(theta))
            times.append(time.perf_counter() - start)
    return times


def same_as_recorded(folder: Path, trials: int, name: str) -> bool:
    """Whether the written journal holds exactly what real records write (times aside)."""
    import sqlite3

    folder.mkdir(exist_ok=True)
    a, b = folder / "written.archer.db", folder / "real.archer.db"
    written(a, trials, name)
    Session.create(b, learner=name, seed=SEED).close()
    recorded(b, trials)

    def rows(path: Path) -> list[tuple[object, ...]]:
        with sqlite3.connect(path) as conn:
            return (
                conn.execute("SELECT block, first, count, thetas, feedback FROM blocks").fetchall()
                + conn.execute("SELECT trial, theta, state, digest FROM pending").fetchall()
            )

    return rows(a) == rows(b)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sizes", type=int, nargs="+", default=[100, 1_000, 10_000])
    parser.add_argument("--records", type=int, default=20, help="K: timed records per size")
    parser.add_argument(
        "--learner", action="append", help="a learner name (repeatable); default both"
    )
    args = parser.parse_args()
    if min(args.sizes) <= args.records or args.records < 1:
        parser.error("every size must exceed --records, and --records must be at least 1")
    names = args.learner or ["archer", "robust_archer"]
    table = Table(title="session journal: record time and size")
    for column in (
        "learner",
        "trials",
        "record median (ms)",
        "record max (ms)",
        "size (kB)",
        "bytes/trial",
    ):
        table.add_column(column, justify="right")
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        for name in names:
            if not same_as_recorded(folder / name, min(args.sizes), name):
                raise SystemExit(f"the written {name} journal differs from one of real records")
        for name, size in ((n, s) for n in names for s in args.sizes):
            path = folder / f"{name}-{size}.archer.db"
            written(path, size - args.records, name)
            times = recorded(path, args.records)
            nbytes = path.stat().st_size
            table.add_row(
                name,
                f"{size:,}",
                f"{1e3 * statistics.median(times):.1f}",
                f"{1e3 * max(times):.1f}",
                f"{nbytes / 1e3:,.0f}",
                f"{nbytes / size:.0f}",
            )
    Console().print(table)


if __name__ == "__main__":
    main()
