"""Camera feedback without calibration: accuracy, refusals, confidence, speed, calibration memory,
and the closed loop against the numeric loop.

    PYTHONPATH=src nice -n 10 python benchmarks/bench_vision.py --images 200 --sessions 100
    PYTHONPATH=src python benchmarks/bench_vision.py --images 20 --sessions 5 --timed 10  # quick

Part 1 draws ``--images`` photos of each named set (:func:`archer.vision.scenes.make_set`:
``clean``, ``typical``, ``hard``, ``real_arrow``; photo i from ``SeedSequence(2026,
spawn_key=(crc32(name), i))``) and detects each with the shipped defaults and no calibration,
told only the face's diameter (and given the previous photo where an older arrow is in it). An
*answer* is a detection at confidence ≥ 0.5; a *confidently wrong* answer is one more than 5 cm
off. Part 2 bins the confidence of every detection against the fraction within 2 cm (the
calibration curve; ``--figure`` writes it). Part 3 times :func:`detect` alone on decoded arrays
at 640×480 and 1280×960. Part 4 measures the peak resident memory of ``archer vision
calibrate`` on 4, 16 and 64 rendered photos, each in its own process (``--calibration``).
Part 5 runs ``--sessions`` sessions of ``--learner`` (default robust ARCHER; stop at the first
measured hit within 5 cm, at most 60 shots) with simulator feedback and through the camera
(``run_camera_session``, 1280×960 photos with the typical set's imaging conditions).
"""

from __future__ import annotations

import argparse
import importlib
import itertools
import os
import subprocess
import sys
import tempfile
import time
import zlib
from collections.abc import Callable
from pathlib import Path

import numpy as np
from joblib import Parallel, delayed

from archer import ArcheryTask, run_session
from archer.learners.registry import make_learner
from archer.runs.camera import run_camera_session
from archer.vision import DetectorConfig, VisionError, detect
from archer.vision.scenes import SET_NAMES, SETS, make_sample

ROOT_SEED = 2026
GOALS = {"clean": (95, 2), "typical": (90, 3), "hard": (60, 6), "real_arrow": (70, 8)}


def sample(name: str, i: int, size: tuple[int, int] = (640, 480)):
    """Photo ``i`` of set ``name``."""
    key = zlib.crc32(name.encode())
    return make_sample(SETS[name], np.random.SeedSequence(ROOT_SEED, spawn_key=(key, i)), size)


def one_image(name: str, i: int) -> dict[str, object]:
    """Outcome, error (m, nan if none), confidence and orientation of photo ``i`` of ``name``."""
    shot = sample(name, i)
    config = DetectorConfig(face_diameter=shot.face_diameter, tip_diameter=shot.tip_diameter)
    row: dict[str, object] = {"set": name, "style": shot.style, "error": np.nan, "conf": 0.0}
    try:
        found = detect(shot.image, config=config, previous=shot.previous)
    except VisionError as exc:
        row["outcome"] = type(exc).__name__
        return row
    row.update(
        outcome="answer" if found.reliable else "low confidence",
        error=float(np.linalg.norm(found.hit - shot.hit)),
        conf=found.confidence,
        orientation=found.orientation,
    )
    return row


def accuracy(rows: list[dict[str, object]]) -> None:
    print("\n## Without calibration: answers (confidence ≥ 0.5) and their errors\n")
    print(
        "| set | photos | answered % (goal) | median mm (goal) | p95 mm | within 2 cm % | "
        "> 5 cm at ≥ 0.5 | refusals |"
    )
    print("|---|---:|---:|---:|---:|---:|---:|---|")
    for name in SET_NAMES:
        mine = [r for r in rows if r["set"] == name]
        if not mine:
            continue
        ans = np.array([r["outcome"] == "answer" for r in mine])
        err = 1000 * np.array([float(r["error"]) for r in mine])  # type: ignore[arg-type]
        e = err[ans]
        goal_a, goal_m = GOALS[name]
        refusals: dict[str, int] = {}
        for r in mine:
            if r["outcome"] != "answer":
                refusals[str(r["outcome"])] = refusals.get(str(r["outcome"]), 0) + 1
        med = f"{np.median(e):.2f}" if e.size else "–"
        p95 = f"{np.percentile(e, 95):.2f}" if e.size else "–"
        within = f"{100 * np.mean(e <= 20):.1f}" if e.size else "–"
        print(
            f"| {name} | {len(mine)} | {100 * ans.mean():.1f} ({goal_a}) | {med} ({goal_m}) | "
            f"{p95} | {within} | {int(np.sum(e > 50))} | "
            + ", ".join(f"{k} {v}" for k, v in sorted(refusals.items(), key=lambda kv: -kv[1]))
            + " |"
        )


def calibration_curve(rows: list[dict[str, object]], figure: str | None) -> None:
    got = [r for r in rows if np.isfinite(float(r["error"]))]  # type: ignore[arg-type]
    conf = np.array([float(r["conf"]) for r in got])  # type: ignore[arg-type]
    ok = np.array([float(r["error"]) <= 0.02 for r in got])  # type: ignore[arg-type]
    edges = np.array([0.0, 0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 0.9, 1.0001])
    print("\n## Calibration: confidence of every detection vs. within 2 cm\n")
    print("| confidence | detections | within 2 cm % |\n|---|---:|---:|")
    centres, fractions = [], []
    for lo, hi in itertools.pairwise(edges):
        sel = (conf >= lo) & (conf < hi)
        if sel.any():
            print(f"| {lo:.1f}–{min(hi, 1.0):.1f} | {sel.sum()} | {100 * ok[sel].mean():.1f} |")
            centres.append(float(conf[sel].mean()))
            fractions.append(float(ok[sel].mean()))
    hard = [r for r in got if r["set"] == "hard" and float(r["conf"]) >= 0.5]  # type: ignore[arg-type]
    if hard:
        within = np.mean([float(r["error"]) <= 0.02 for r in hard])  # type: ignore[arg-type]
        print(f"\nhard set, answers at confidence ≥ 0.5 within 2 cm: {100 * within:.1f} %")
    if figure:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        fig, ax = plt.subplots(figsize=(4.5, 3.4))
        ax.plot(centres, fractions, "o-", label="renderer's four sets")
        ax.axvline(0.5, color="grey", lw=0.8, ls="--")
        ax.set_xlabel("confidence (bin mean)")
        ax.set_ylabel("fraction within 2 cm")
        ax.set_ylim(0, 1.02)
        ax.set_xlim(0, 1)
        ax.legend(loc="lower right")
        fig.tight_layout()
        fig.savefig(figure, dpi=120)
        print(f"\nwrote {figure}")


def timing(n: int, compare: str | None = None, rounds: int = 1) -> None:
    """Median and p95 time of :func:`detect` on ``n`` typical photos per size; with ``compare``
    (the ``src`` folder of another checkout) its ``detect`` is timed too, the two taking turns
    on the same photos for ``rounds`` rounds each, so both see the same load."""
    print(f"\n## Detection time ({n} typical photos per size, one process)\n")
    print(f"load average before: {os.getloadavg()[0]:.2f} (1 min) on {os.cpu_count()} cores\n")
    detectors = {"this checkout": (detect, VisionError)}
    if compare:
        detectors[compare] = other_detect(compare)
    print("| detector | size | median ms | p95 ms |\n|---|---|---:|---:|")
    for size in ((640, 480), (1280, 960)):
        shots = [sample("typical", i, size) for i in range(n)]
        times: dict[str, list[float]] = {name: [] for name in detectors}
        refusals = tuple(error for _, error in detectors.values())
        for k, shot in itertools.product(range(rounds + 1), shots):  # round 0 warms up
            order = list(detectors.items())[:: 1 if k % 2 else -1]
            for name, (run, _) in order:
                config = DetectorConfig(face_diameter=shot.face_diameter)
                start = time.perf_counter()
                try:
                    run(shot.image, config=config)
                except refusals:  # a lazily imported error may be the other checkout's
                    pass
                if k:
                    times[name].append(1000 * (time.perf_counter() - start))
        for name, t in times.items():
            row = f"{np.median(t):.1f} | {np.percentile(t, 95):.1f}"
            print(f"| {name} | {size[0]}×{size[1]} | {row} |")
    print(f"\nload average after: {os.getloadavg()[0]:.2f}")


def other_detect(src: str) -> tuple[Callable[..., object], type[Exception]]:
    """``detect`` and ``VisionError`` of the ``archer`` package under ``src``, imported beside
    this one (its modules under their own names, then this checkout's put back)."""
    mine = {k: v for k, v in sys.modules.items() if k == "archer" or k.startswith("archer.")}
    for k in mine:
        del sys.modules[k]
    sys.path.insert(0, src)
    try:
        other = importlib.import_module("archer.vision")
        errors = importlib.import_module("archer.vision.errors")
        for k in [k for k in sys.modules if k == "archer" or k.startswith("archer.")]:
            sys.modules[f"_compared.{k}"] = sys.modules.pop(k)
    finally:
        sys.path.remove(src)
        sys.modules.update(mine)
    return other.detect, errors.VisionError


def calibration_memory(counts: list[int]) -> None:
    """Peak resident memory of ``archer vision calibrate`` on the first N of max(counts) photos
    rendered by ``archer vision render`` (each run a fresh process, its own peak from
    ``os.wait4``)."""
    print("\n## Calibration memory: `archer vision calibrate` on N photos (640×480)\n")
    print(f"load average before: {os.getloadavg()[0]:.2f} (1 min)\n")
    print("| photos | peak RSS MiB | seconds |\n|---:|---:|---:|")
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        run = [sys.executable, "-m", "archer", "vision"]
        subprocess.run(
            [*run, "render", str(folder), "--count", str(max(counts))],
            check=True,
            stdout=subprocess.DEVNULL,
        )
        photos = sorted(str(p) for p in folder.glob("shot_*.jpg") if ".previous" not in p.name)
        for n in counts:
            start = time.perf_counter()
            proc = subprocess.Popen(
                [*run, "calibrate", *photos[:n], "--out", str(folder / "colours.json")],
                stdout=subprocess.DEVNULL,
            )
            _, status, usage = os.wait4(proc.pid, 0)
            if status != 0:
                raise RuntimeError(f"archer vision calibrate on {n} photos failed ({status})")
            seconds = time.perf_counter() - start
            print(f"| {n} | {usage.ru_maxrss / 1024:.1f} | {seconds:.1f} |")  # KiB on Linux
    print(f"\nload average after: {os.getloadavg()[0]:.2f}")


def one_session(seed: int, learner: str) -> dict[str, object]:
    """First hits of the numeric and the closed loop for ``learner`` with seed ``seed``."""
    task = ArcheryTask()
    numeric = run_session(
        task, make_learner(learner, task.theta0, seed=seed), trials=60, stop_within=0.05
    )
    closed = run_camera_session(
        task,
        make_learner(learner, task.theta0, seed=seed),
        trials=60,
        stop_within=0.05,
        seed=np.random.SeedSequence(seed, spawn_key=(1,)),
    )
    return {
        "numeric": numeric.first_hit(0.05) or np.inf,
        "closed_stop": closed.n_trials if closed.stop_reason == "within" else np.inf,
        "closed_true": closed.first_hit(0.05) or np.inf,
        "unmeasured": sum(not t.told for t in closed.trials),
        "errors": closed.measurement_errors.tolist(),
    }


def sessions(n: int, jobs: int, learner: str) -> None:
    res = Parallel(n_jobs=jobs)(delayed(one_session)(s, learner) for s in range(n))
    print(f"\n## The closed loop: first hit within 5 cm, {learner}, {n} sessions (60 shots max)\n")
    print("| loop | solved % | median | mean (solved) |\n|---|---:|---:|---:|")
    for label, key in (
        ("numeric (simulator feedback)", "numeric"),
        ("camera: shot where the loop stopped", "closed_stop"),
        ("camera: first true hit", "closed_true"),
    ):
        v = np.array([float(r[key]) for r in res])  # type: ignore[arg-type]
        done = v[np.isfinite(v)]
        print(
            f"| {label} | {100 * done.size / v.size:.1f} | {np.median(v):.1f} | {done.mean():.2f} |"
        )
    errs = 1000 * np.concatenate([r["errors"] for r in res])  # type: ignore[misc]
    print(
        f"\ncamera loop: {sum(int(r['unmeasured']) for r in res)} shots unmeasured (told as "  # type: ignore[call-overload]
        f"failures); measurement error of told shots median {np.median(errs):.2f} mm, max "
        f"{errs.max():.2f} mm ({errs.size} shots)"
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--images", type=int, default=200, help="photos per set")
    parser.add_argument("--timed", type=int, default=30, help="photos timed per size")
    parser.add_argument("--sessions", type=int, default=100)
    parser.add_argument("--learner", default="robust_archer", help="the closed loop's learner")
    parser.add_argument("--jobs", type=int, default=1)
    parser.add_argument("--figure", default=None, help="write the calibration curve here")
    parser.add_argument("--compare", default=None, help="time this src folder's detect too")
    parser.add_argument("--rounds", type=int, default=1, help="timing rounds per detector")
    parser.add_argument("--sets", default=",".join(SET_NAMES))
    parser.add_argument(
        "--calibration", default="4,16,64", help="photo counts for the memory row ('' skips)"
    )
    args = parser.parse_args()
    print(f"load average at start: {os.getloadavg()} on {os.cpu_count()} cores")
    names = args.sets.split(",")
    if args.images:
        rows = Parallel(n_jobs=args.jobs)(
            delayed(one_image)(name, i) for name in names for i in range(args.images)
        )
        accuracy(rows)
        calibration_curve(rows, args.figure)
    if args.timed:
        timing(args.timed, args.compare, args.rounds)
    if args.calibration:
        calibration_memory([int(n) for n in args.calibration.split(",")])
    if args.sessions:
        sessions(args.sessions, args.jobs, args.learner)


if __name__ == "__main__":
    main()
