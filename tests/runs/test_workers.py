"""Worker processes end when the sweep that started them is killed."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import pytest

SRC = str(Path(__file__).resolve().parents[2] / "src")
pytestmark = pytest.mark.skipif(not Path("/proc/self/stat").exists(), reason="needs Linux /proc")


def _children(pid: int) -> set[int]:
    """Every live descendant of ``pid`` (from /proc)."""
    parents = {}
    for entry in Path("/proc").iterdir():
        if entry.name.isdigit():
            try:
                stat = (entry / "stat").read_text()
            except OSError:
                continue
            fields = stat.rsplit(")", 1)[1].split()
            if fields[0] != "Z":
                parents[int(entry.name)] = int(fields[1])
    out, frontier = set(), {pid}
    while frontier:
        frontier = {p for p, parent in parents.items() if parent in frontier} - out
        out |= frontier
    return out


def _alive(pids: set[int]) -> set[int]:
    alive = set()
    for pid in pids:
        try:
            state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
        except OSError:
            continue
        if state != "Z":
            alive.add(pid)
    return alive


def test_loky_workers_end_when_their_parent_is_killed(tmp_path):
    script = tmp_path / "run.py"
    script.write_text(
        textwrap.dedent(
            f"""
            from archer.runs.sweep import sweep
            config = {{
                "name": "w", "root_seed": 1, "seeds": 200, "trials": 60, "chunk_size": 1,
                "learners": [{{"name": "archer"}}], "tasks": [{{"preset": "paper"}}],
            }}
            sweep(config, {str(tmp_path / "w.sqlite")!r}, n_jobs=2,
                  progress=lambda done, total: print("stored", done, flush=True))
            """
        )
    )
    env = {**os.environ, "PYTHONPATH": SRC}
    parent = subprocess.Popen(
        [sys.executable, str(script)], stdout=subprocess.PIPE, text=True, env=env
    )
    assert parent.stdout is not None
    assert parent.stdout.readline().startswith("stored")  # the workers are at work
    workers = _children(parent.pid)
    assert len(workers) >= 2
    parent.send_signal(signal.SIGKILL)
    parent.wait()
    deadline = time.monotonic() + 30  # a timeout, not a speed requirement: they poll every 0.5 s
    while _alive(workers) and time.monotonic() < deadline:
        time.sleep(0.2)
    left = _alive(workers)
    for pid in left:  # never leave them behind, whatever the outcome
        os.kill(pid, signal.SIGKILL)
    assert not left


def test_a_learner_registered_in_a_script_runs_in_two_workers(tmp_path):
    """The docs' example: register in a script (a class of ``__main__`` and a named variant of a
    shipped class), then ``sweep(..., n_jobs=2)``; the workers know both."""
    script = tmp_path / "mine.py"
    script.write_text(
        textwrap.dedent(
            f"""
            from archer import ARCHER, sweep
            from archer.learners.registry import register_learner

            class Mine(ARCHER):
                name = "mine"

            register_learner("mine", Mine)
            register_learner("cma", ARCHER, n_best=4)
            config = {{
                "name": "m", "root_seed": 1, "seeds": 4, "trials": 10, "chunk_size": 1,
                "learners": [{{"name": "mine"}}, {{"name": "cma"}}],
                "tasks": [{{"preset": "paper"}}],
            }}
            outcome = sweep(config, {str(tmp_path / "m.sqlite")!r}, n_jobs=2)
            print("ran", outcome.ran)
            """
        )
    )
    env = {**os.environ, "PYTHONPATH": SRC}
    done = subprocess.run(
        [sys.executable, str(script)], capture_output=True, text=True, env=env, timeout=300
    )
    assert done.returncode == 0, done.stderr
    assert done.stdout.split() == ["ran", "8"]
