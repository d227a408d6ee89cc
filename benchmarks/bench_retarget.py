"""Learn once, aim anew: a new target, a moved face and drift, against restarted peers.

Every trial is judged on the truth (the noise-free outcome of the commanded θ on that trial's
system, against that trial's target), as in ``bench_robot.py``. Three tables:

1. **New target.** ``robust_archer`` converges on the paper task's centre in 30 trials; then a
   new target uniform on the 0.5 m face. *memory*: the same learner, retargeted. The peers
   (published ARCHER, DFO-LS, CMA-ES) and ``robust_archer`` without its memory are restarted at
   the old trial closest to the new target. Trials to the first hit within 5 cm after the change.
2. **Moved face.** The same 30 trials at 2.2 m; then the face stands at a distance uniform in
   2–4 m. *from the old trials*: ``RobustARCHER.from_history``; *same learner*: the learner
   goes on, told nothing (its change detector must notice); *no forgetting*: the same learner
   with ``change_alpha=0``; the others restarted as in 1.
3. **Drift.** The ``drift`` preset (drag; bow speed −5 % linearly and a cross-wind turning
   −1.5 → +1.5 m/s over 300 trials; observation noise 1 cm) and the same task held still:
   the share of trials 50–300 within 5 cm, with and without forgetting.

Run from the source checkout (``--jobs`` joblib workers; the figures go to ``--figures``):

    python benchmarks/bench_retarget.py                        # 1,000 sessions per row
    python benchmarks/bench_retarget.py --sessions 100 --drift-sessions 20
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path
from typing import Any

import numpy as np
from joblib import Parallel, delayed

from archer.learners.base import History
from archer.learners.registry import learner_entry
from archer.runs.schedule import run_schedule
from archer.runs.seeds import session_seeds
from archer.tasks.changing import ChangingArchery
from archer.tasks.noise import core_task
from archer.tasks.presets import make_task

ROOT, OLD_TRIALS, AFTER, RADIUS = 2024, 30, 20, 0.05
PEERS = ("archer", "dfols", "cma_es")


def old_session(cell: str, i: int, every: int = OLD_TRIALS) -> tuple[Any, Any, History]:
    """Session ``i``'s seeds, its changing task and the 30 converged trials at 2.2 m before it."""
    seeds = session_seeds(ROOT, cell, i)
    name = "moving_target" if cell == "target" else "moved_face"
    task = make_task(name, seeds.task, every=every, **({"phases": 2} if cell == "target" else {}))
    old = run_schedule(
        ChangingArchery(), learner_entry("robust_archer"), OLD_TRIALS, seed=seeds.learner
    )
    return seeds, task, History(old.thetas, old.feedback)


def after_change(cell: str, i: int, row: str) -> int:
    """Trials from the change to the first hit (AFTER + 1 if none) of one row of table 1 or 2."""
    seeds, task, prior = old_session(cell, i)
    core = core_task(task)
    assert isinstance(core, ChangingArchery)
    new = ChangingArchery(
        targets=[core.target_at(OLD_TRIALS)], distances=[core.system_at(OLD_TRIALS).distance]
    )
    options: dict[str, Any] = {}
    if row in ("memory", "same learner", "no forgetting"):  # phase 0 is the old session itself
        options = {"change_alpha": 0.0} if row == "no forgetting" else {}
        out = run_schedule(
            task,
            learner_entry("robust_archer"),
            OLD_TRIALS + AFTER,
            seed=seeds.learner,
            **options,
        )
        first = out.first_hits(RADIUS)[1]
    else:
        name, policy = {
            "from the old trials": ("robust_archer", "memory"),
            "robust_archer restarted": ("robust_archer", "restart"),
        }.get(row, (row, "restart"))
        out = run_schedule(
            new, learner_entry(name), AFTER, seed=seeds.learner, policy=policy, prior=prior
        )
        first = out.first_hits(RADIUS)[0]
    return AFTER + 1 if first is None else first


def drift_session(i: int, still: bool, alpha: float | None) -> np.ndarray:
    """The true distance of every trial of one 300-trial session of the drift preset."""
    seeds = session_seeds(ROOT, "drift", i)
    task = make_task("drift", seeds.task, **({"speed": 1.0, "wind": -1.5} if still else {}))
    options = {} if alpha is None else {"change_alpha": alpha}
    out = run_schedule(task, learner_entry("robust_archer"), 300, seed=seeds.learner, **options)
    return out.true_distances


def describe(firsts: np.ndarray) -> str:
    """median, share hit on the 1st trial, by the 2nd, by the 3rd, mean (a miss counts AFTER+1)."""
    return (
        f"{np.median(firsts):>6g} {np.mean(firsts <= 1):>7.1%} {np.mean(firsts <= 2):>7.1%} "
        f"{np.mean(firsts <= 3):>7.1%} {np.mean(firsts):>6.2f} {np.mean(firsts > AFTER):>7.1%}"
    )


def table(cell: str, rows: tuple[str, ...], sessions: int, jobs: int) -> dict[str, np.ndarray]:
    """Print one table of first hits after the change; return every row's first hits."""
    head = f"{'':<26} {'median':>6} {'1st':>7} {'<=2nd':>7} {'<=3rd':>7} {'mean':>6} {'none':>7}"
    print(head)
    out = {}
    for row in rows:
        firsts = np.array(
            Parallel(n_jobs=jobs)(delayed(after_change)(cell, i, row) for i in range(sessions))
        )
        out[row] = firsts
        print(f"{row:<26} {describe(firsts)}", flush=True)
    return out


def figures(folder: Path, firsts: dict[str, dict[str, np.ndarray]], drift: dict[str, Any]) -> None:
    """docs/img/retarget_first_hits.png and docs/img/retarget_drift.png."""
    from matplotlib.figure import Figure

    fig = Figure(figsize=(10, 3.6), layout="constrained")
    for ax, (title, rows) in zip(fig.subplots(1, 2), firsts.items(), strict=True):
        k = np.arange(1, AFTER + 1)
        for row, values in rows.items():
            ax.step(k, [np.mean(values <= j) for j in k], where="post", label=row)
        ax.set(title=title, xlabel="trials after the change", ylabel="share of sessions hit")
        ax.set_xticks(range(1, AFTER + 1, 2))
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
    fig.savefig(folder / "retarget_first_hits.png", dpi=110)
    fig = Figure(figsize=(6, 3.6), layout="constrained")
    ax = fig.subplots()
    for label, distances in drift.items():
        ax.plot(np.arange(1, 301), np.mean(distances < RADIUS, axis=0), label=label)
    ax.set(xlabel="trial", ylabel="share of sessions within 5 cm", ylim=(0, 1.02))
    ax.set_title("drift: bow speed −5 %, wind −1.5 → +1.5 m/s, noise 1 cm")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    fig.savefig(folder / "retarget_drift.png", dpi=110)


def main() -> None:
    """Print the three tables; write the figures."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sessions", type=int, default=1000, help="sessions per row, tables 1-2")
    parser.add_argument("--drift-sessions", type=int, default=1000, help="sessions, table 3")
    parser.add_argument("--jobs", type=int, default=1, help="joblib workers")
    parser.add_argument("--figures", type=Path, default=None, help="folder for the figures")
    args = parser.parse_args()
    start = time.perf_counter()
    firsts = {}
    print(f"1. new target on the face after {OLD_TRIALS} trials ({args.sessions} sessions)")
    rows = ("memory", "robust_archer restarted", *PEERS)
    firsts["new target on the face"] = table("target", rows, args.sessions, args.jobs)
    print(f"\n2. face moved to 2-4 m after {OLD_TRIALS} trials at 2.2 m ({args.sessions} sessions)")
    rows = ("from the old trials", "same learner", "no forgetting", "robust_archer restarted")
    firsts["face moved to 2–4 m"] = table("face", (*rows, *PEERS), args.sessions, args.jobs)
    n = args.drift_sessions
    print(f"\n3. drift, robust_archer, trials 50-300 within 5 cm ({n} sessions)")
    drift = {}
    for label, still, alpha in (
        ("drift, forgetting", False, None),
        ("drift, no forgetting", False, 0.0),
        ("still, forgetting", True, None),
        ("still, no forgetting", True, 0.0),
    ):
        distances = np.array(
            Parallel(n_jobs=args.jobs)(delayed(drift_session)(i, still, alpha) for i in range(n))
        )
        drift[label] = distances
        within = distances[:, 49:] < RADIUS
        worst = np.min(np.mean(within, axis=1))
        print(f"{label:<22} {np.mean(within):>7.2%}  (worst session {worst:.1%})", flush=True)
    print(f"\n({time.perf_counter() - start:.0f} s)")
    if args.figures is not None:
        figures(args.figures, firsts, {k: v for k, v in drift.items() if k.startswith("drift")})


if __name__ == "__main__":
    main()
