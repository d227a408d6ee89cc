"""Camera feedback: detector accuracy and speed, and the closed loop against the numeric loop.

    PYTHONPATH=src python benchmarks/bench_vision.py                 # 1,000 images, 100 sessions
    PYTHONPATH=src python benchmarks/bench_vision.py --images 100 --sessions 10   # quick look

Part 1 renders ``--images`` photos of the benchmark's distribution (random hit on the face, camera
pose, lighting, noise, blur and JPEG; :func:`archer.vision.render.random_rendering`, image i from
``SeedSequence(2026, spawn_key=(i,))``) and detects each. A *silent wrong answer* is a detection
more than 5 cm off that was returned as reliable (confidence ≥ 0.5). Timing: :func:`detect` alone
on the decoded 640×480 array, one process, after a warm-up call.

Part 2 runs ``--sessions`` ARCHER sessions (seed s = 0..n−1, default hyper-parameters, stop at
the first hit within 5 cm, at most 60 shots) twice: the numeric loop (``run_session`` on the
simulator) and the closed loop (``run_camera_session``: every feedback measured in a 1280×960
photo of the whole boss).
"""

from __future__ import annotations

import argparse
import time

import numpy as np
from joblib import Parallel, delayed

from archer import ARCHER, ArcheryTask, run_session
from archer.runs.camera import run_camera_session
from archer.vision import VisionError, default_model, detect
from archer.vision.scenes import random_rendering

ROOT_SEED = 2026


def one_image(i: int) -> tuple[str, float, float]:
    """(outcome, error in metres or nan, confidence or nan) of image ``i``."""
    shot = random_rendering(np.random.SeedSequence(ROOT_SEED, spawn_key=(i,)))
    try:
        found = detect(shot.image)
    except VisionError as exc:
        return type(exc).__name__, np.nan, np.nan
    error = float(np.linalg.norm(found.hit - shot.hits[0]))
    return ("reliable" if found.reliable else "low confidence"), error, found.confidence


def detection_times(n: int) -> np.ndarray:
    """Seconds per :func:`detect` call on ``n`` images, in this process."""
    default_model().lookup_table  # noqa: B018 - build the table before timing
    times = []
    for i in range(n):
        image = random_rendering(np.random.SeedSequence(ROOT_SEED, spawn_key=(i,))).image
        start = time.perf_counter()
        try:
            detect(image)
        except VisionError:
            pass
        times.append(time.perf_counter() - start)
    return np.array(times)


def one_session(seed: int) -> dict[str, float]:
    """First hits of the numeric and the closed loop for ARCHER seed ``seed``."""
    task = ArcheryTask()
    numeric = run_session(task, ARCHER(task.theta0, seed=seed), trials=60, stop_within=0.05)
    closed = run_camera_session(
        task,
        ARCHER(task.theta0, seed=seed),
        trials=60,
        stop_within=0.05,
        seed=np.random.SeedSequence(seed, spawn_key=(1,)),
    )
    last = closed.trials[-1]
    stop_true = np.inf if last.true_hit is None else float(np.hypot(*last.true_hit))
    return {
        "numeric": numeric.first_hit(0.05) or np.inf,
        "closed_stop": closed.n_trials if closed.stop_reason == "within" else np.inf,
        "closed_true": closed.first_hit(0.05) or np.inf,
        "stop_true_distance": stop_true,
        "unmeasured": sum(not t.told for t in closed.trials),
        "fallbacks": sum(t.fallback for t in closed.trials),
        "errors": closed.measurement_errors.tolist(),
    }


def summary(values: np.ndarray) -> str:
    done = values[np.isfinite(values)]
    q = np.percentile(done, [25, 50, 75, 90]) if done.size else [np.nan] * 4
    top = done.max() if done.size else np.nan
    return (
        f"{q[0]:5.1f} {q[1]:6.1f} {q[2]:5.1f} {q[3]:5.1f} {top:5.0f}"
        f" {np.mean(done):6.2f} {values.size - done.size:6d}"
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--images", type=int, default=1000)
    parser.add_argument("--timed", type=int, default=200, help="images timed in one process")
    parser.add_argument("--sessions", type=int, default=100)
    parser.add_argument("--jobs", type=int, default=2)
    args = parser.parse_args()

    rows = Parallel(n_jobs=args.jobs)(delayed(one_image)(i) for i in range(args.images))
    outcomes = np.array([r[0] for r in rows])
    errors = np.array([r[1] for r in rows])
    conf = np.array([r[2] for r in rows])
    print(f"\n## Detector accuracy over {args.images} rendered 640x480 images\n")
    print("| outcome | images |\n|---|---:|")
    for name in sorted(set(outcomes), key=lambda n: -np.sum(outcomes == n)):
        print(f"| {name} | {np.sum(outcomes == name)} |")
    rel = outcomes == "reliable"
    got = np.isfinite(errors)
    print("\n| hit error (mm) | median | p95 | p99 | max |\n|---|---:|---:|---:|---:|")
    for label, sel in (("reliable detections", rel), ("all detections", got)):
        e = 1000 * errors[sel]
        print(
            f"| {label} ({sel.sum()}) | {np.median(e):.2f} | {np.percentile(e, 95):.2f} | "
            f"{np.percentile(e, 99):.2f} | {e.max():.2f} |"
        )
    silent = int(np.sum(rel & (errors > 0.05)))
    print(
        f"\nerrors > 1.5 cm: {int(np.sum(got & (errors > 0.015)))}; > 5 cm: "
        f"{int(np.sum(got & (errors > 0.05)))}, of which returned as reliable (silent wrong "
        f"answers): {silent}; median confidence {np.nanmedian(conf):.2f}"
    )

    times = 1000 * detection_times(args.timed)
    print(f"\n## Detection time, 640x480, one process, {args.timed} images\n")
    print("| median ms | p95 ms | max ms |\n|---:|---:|---:|")
    print(f"| {np.median(times):.1f} | {np.percentile(times, 95):.1f} | {times.max():.1f} |")

    if args.sessions:
        res = Parallel(n_jobs=args.jobs)(delayed(one_session)(s) for s in range(args.sessions))
        print(f"\n## First hit within 5 cm, ARCHER, {args.sessions} sessions (shots, 60 max)\n")
        print("| loop | p25 | median | p75 | p90 | max | mean | no hit |")
        print("|---|---:|---:|---:|---:|---:|---:|---:|")
        for label, key in (
            ("numeric (simulator feedback)", "numeric"),
            ("closed: shot where the loop stopped", "closed_stop"),
            ("closed: first true hit", "closed_true"),
        ):
            cells = summary(np.array([r[key] for r in res], float)).split()
            print(f"| {label} | " + " | ".join(cells) + " |")
        stop_d = np.array([r["stop_true_distance"] for r in res])
        errs = 1000 * np.concatenate([r["errors"] for r in res])
        print(
            f"\nclosed loop: {sum(r['unmeasured'] for r in res)} shots unmeasured (not told), "
            f"{sum(r['fallbacks'] for r in res)} fallback shots; stops whose true hit was "
            f"outside 5 cm: {int(np.sum(np.isfinite(stop_d) & (stop_d >= 0.05)))}; measurement "
            f"error of told shots median {np.median(errs):.2f} mm, p95 "
            f"{np.percentile(errs, 95):.2f} mm, max {errs.max():.2f} mm ({errs.size} shots)"
        )


if __name__ == "__main__":
    main()
