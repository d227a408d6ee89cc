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
   with ``change_alpha=0`` from the change on; the others restarted as in 1.
3. **Drift.** The ``drift`` preset (drag; bow speed −5 % linearly and a cross-wind turning
   −1.5 → +1.5 m/s over 300 trials; observation noise 1 cm) and the same task held still:
   the share of trials 50–300 within 5 cm, with and without forgetting.
4. **Stationary scenarios.** ``robust_archer``'s first hit on six benchmark scenarios of 60
   trials, with and without forgetting: on a system that does not change it should lose
   nothing.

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
from archer.learners.robust import RobustARCHER
from archer.runs.schedule import run_schedule
from archer.runs.seeds import session_seeds
from archer.tasks.changing import ChangingArchery
from archer.tasks.noise import core_task, noiseless_outcome
from archer.tasks.presets import make_task

ROOT, OLD_TRIALS, AFTER, RADIUS = 2024, 30, 20, 0.05
PEERS = ("archer", "dfols", "cma_es")
FORGET = None  # change_alpha of the rows "forgetting", "same learner", "from the old trials":
# robust ARCHER's default
SPECIAL = ("from the old trials", "robust_archer restarted")
ROWS = {
    "moving_target": ("memory", "robust_archer restarted", *PEERS),
    "moved_face": (
        "from the old trials",
        "same learner",
        "no forgetting",
        "robust_archer restarted",
        *PEERS,
    ),
}
DRIFT_ROWS = (
    ("drift, forgetting", False, FORGET),
    ("drift, no forgetting", False, 0.0),
    ("still, forgetting", True, FORGET),
    ("still, no forgetting", True, 0.0),
)
STATIONARY = ("paper", "far_start", "drag_wind", "obs_3cm_ctrl", "bow_2pct", "target_10m")
TITLES = (
    f"1. new target on the face after {OLD_TRIALS} trials",
    f"2. face moved to 2-4 m after {OLD_TRIALS} trials at 2.2 m",
)


def after_change(i: int) -> list[int]:
    """Trials from the change to the first hit (AFTER + 1 if none) of every row of tables 1 and
    2 (``ROWS``) in session ``i``; both tables start from the same 30 converged trials."""
    seeds = session_seeds(ROOT, "retarget", i)
    robust = learner_entry("robust_archer")
    old = robust.build(ChangingArchery().theta0, seed=seeds.learner)
    first = run_schedule(ChangingArchery(), robust, OLD_TRIALS, seed=seeds.learner, learner=old)
    prior = History(first.thetas, first.feedback)
    out = []
    for name, rows in ROWS.items():
        extra = {"phases": 2} if name == "moving_target" else {}
        core = core_task(make_task(name, seeds.task, every=OLD_TRIALS, **extra))
        assert isinstance(core, ChangingArchery)
        after = {
            "targets": [core.target_at(OLD_TRIALS)],
            "distances": [core.distance_at(OLD_TRIALS)],
        }
        for row in rows:
            task = ChangingArchery(**after)
            if row in ("memory", "same learner", "no forgetting"):  # the old learner goes on
                state = old.state_dict()
                if row == "no forgetting":
                    state["config"] = {**state["config"], "change_alpha": 0.0}
                result = run_schedule(
                    task,
                    robust,
                    AFTER,
                    seed=seeds.learner,
                    learner=RobustARCHER.from_state(state),
                    stop_within=RADIUS,
                )
            else:
                result = run_schedule(
                    task,
                    robust if row in SPECIAL else learner_entry(row),
                    AFTER,
                    seed=seeds.learner,
                    policy="memory" if row == "from the old trials" else "restart",
                    prior=prior,
                    stop_within=RADIUS,
                )
            hit = result.first_hits(RADIUS)[0]
            out.append(AFTER + 1 if hit is None else hit)
    return out


def drift_session(i: int, still: bool, alpha: float | None) -> np.ndarray:
    """The true distance of every trial of one 300-trial session of the drift preset."""
    seeds = session_seeds(ROOT, "drift", i)
    task = make_task("drift", seeds.task, **({"speed": 1.0, "wind": -1.5} if still else {}))
    options = {} if alpha is None else {"change_alpha": alpha}
    out = run_schedule(task, learner_entry("robust_archer"), 300, seed=seeds.learner, **options)
    return out.true_distances


def stationary_first_hit(scenario: str, i: int, alpha: float | None) -> int:
    """Table 4: the first trial whose commanded θ hits within 5 cm on the truth (61: none)."""
    seeds = session_seeds(ROOT, scenario, i)
    task = make_task(scenario, seeds.task)
    options = {} if alpha is None else {"change_alpha": alpha}
    learner = learner_entry("robust_archer").build(task.theta0, seed=seeds.learner, **options)
    for t in range(60):
        theta = learner.ask()
        if noiseless_outcome(task, theta).distance < RADIUS:
            return t + 1
        learner.tell(theta, task.evaluate(theta).feedback)
    return 61


def describe(firsts: np.ndarray) -> str:
    """median, share hit on the 1st trial, by the 2nd, by the 3rd, mean (a miss counts AFTER+1)."""
    return (
        f"{np.median(firsts):>6g} {np.mean(firsts <= 1):>7.1%} {np.mean(firsts <= 2):>7.1%} "
        f"{np.mean(firsts <= 3):>7.1%} {np.mean(firsts):>6.2f} {np.mean(firsts > AFTER):>7.1%}"
    )


def tables(sessions: int, jobs: int) -> dict[str, dict[str, np.ndarray]]:
    """Print tables 1 and 2 of first hits after the change; return every row's first hits."""
    done = Parallel(n_jobs=jobs)(delayed(after_change)(i) for i in range(sessions))
    firsts = np.array(done).reshape(sessions, -1)
    head = f"{'':<26} {'median':>6} {'1st':>7} {'<=2nd':>7} {'<=3rd':>7} {'mean':>6} {'none':>7}"
    out: dict[str, dict[str, np.ndarray]] = {}
    column = 0
    for rows, title in zip(ROWS.values(), TITLES, strict=True):
        print(f"\n{title} ({sessions} sessions)\n{head}")
        out[title] = {}
        for row in rows:
            out[title][row] = firsts[:, column]
            print(f"{row:<26} {describe(firsts[:, column])}", flush=True)
            column += 1
    return out


def stationary(sessions: int, jobs: int) -> None:
    """Table 4: robust_archer's mean first hit on the stationary benchmark scenarios, with and
    without its forgetting, and the share of sessions whose first hit is the same."""
    print(f"\n4. stationary scenarios, robust_archer, first hit ({sessions} sessions)")
    print(f"{'':<14} {'forgetting':>10} {'without':>8} {'same':>6}")
    for scenario in STATIONARY:
        a, b = (
            np.array(
                Parallel(n_jobs=jobs)(
                    delayed(stationary_first_hit)(scenario, i, alpha) for i in range(sessions)
                )
            )
            for alpha in (FORGET, 0.0)
        )
        print(f"{scenario:<14} {a.mean():>10.2f} {b.mean():>8.2f} {np.mean(a == b):>6.0%}")


def figures(folder: Path, firsts: dict[str, dict[str, np.ndarray]], drift: dict[str, Any]) -> None:
    """docs/img/retarget_first_hits.png and docs/img/retarget_drift.png."""
    from matplotlib.figure import Figure

    if firsts:
        first_hit_figure(folder, firsts)
    if not drift:
        return
    fig = Figure(figsize=(6, 3.6), layout="constrained")
    ax = fig.subplots()
    for label, distances in drift.items():
        ax.plot(np.arange(1, 301), np.mean(distances < RADIUS, axis=0), label=label)
    ax.set(xlabel="trial", ylabel="share of sessions within 5 cm", ylim=(0, 1.02))
    ax.set_title("drift: bow speed −5 %, wind −1.5 → +1.5 m/s, noise 1 cm")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    fig.savefig(folder / "retarget_drift.png", dpi=110)


def first_hit_figure(folder: Path, firsts: dict[str, dict[str, np.ndarray]]) -> None:
    """docs/img/retarget_first_hits.png: the share of sessions hit by each trial after a change."""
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


def main() -> None:
    """Print the three tables; write the figures."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sessions", type=int, default=1000, help="sessions per row, tables 1-2")
    parser.add_argument("--drift-sessions", type=int, default=1000, help="sessions, table 3")
    parser.add_argument(
        "--stationary-sessions", type=int, default=100, help="sessions per scenario, table 4"
    )
    parser.add_argument("--jobs", type=int, default=1, help="joblib workers")
    parser.add_argument("--figures", type=Path, default=None, help="folder for the figures")
    args = parser.parse_args()
    if args.figures is not None:  # before the run: a finished run is not lost to a bad folder
        args.figures.mkdir(parents=True, exist_ok=True)
    start = time.perf_counter()
    firsts = tables(args.sessions, args.jobs) if args.sessions else {}
    n = args.drift_sessions
    drift = {}
    if n:
        print(f"\n3. drift, robust_archer, trials 50-300 within 5 cm ({n} sessions)")
    for label, still, alpha in DRIFT_ROWS if n else ():
        distances = np.array(
            Parallel(n_jobs=args.jobs)(delayed(drift_session)(i, still, alpha) for i in range(n))
        )
        drift[label] = distances
        within = distances[:, 49:] < RADIUS
        worst = np.min(np.mean(within, axis=1))
        print(f"{label:<22} {np.mean(within):>7.2%}  (worst session {worst:.1%})", flush=True)
    if args.stationary_sessions:
        stationary(args.stationary_sessions, args.jobs)
    print(f"\n({time.perf_counter() - start:.0f} s)")
    if args.figures is not None:
        figures(args.figures, firsts, {k: v for k, v in drift.items() if k.startswith("drift")})


if __name__ == "__main__":
    main()
