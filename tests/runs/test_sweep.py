"""Sweeps: the grid, the store, resume, kill -9, backends and bad configs."""

import copy
import os
import signal
import sqlite3
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from archer import ARCHER, run_session
from archer.cli import main
from archer.learners.registry import register_learner
from archer.results.store import ResultsStore
from archer.runs.grid import load_config, parse_config
from archer.runs.seeds import session_seeds
from archer.runs.sweep import chunks, run_job, sweep
from archer.tasks import make_task

SRC = str(Path(__file__).resolve().parents[2] / "src")

CONFIG = {
    "name": "t",
    "root_seed": 11,
    "seeds": 4,
    "trials": 12,
    "chunk_size": 3,
    "learners": [
        {"name": "archer", "grid": {"n_best": [3, 4]}},
        {"name": "power", "options": {"exploration_std": 0.2}},
    ],
    "tasks": [
        {"preset": "paper"},
        {
            "preset": "drag",
            "label": "windy",
            "options": {"wind": [0.0, 1.0, 0.0]},
            "grid": {"observation_std": [0.0, 0.01]},
        },
    ],
}


def config(**changes):
    data = copy.deepcopy(CONFIG)
    data.update(changes)
    return data


def dump(path):
    """Everything a store holds but the wall times, in a canonical order."""
    with sqlite3.connect(f"file:{path}?mode=ro", uri=True) as conn:
        return (
            conn.execute("SELECT * FROM meta ORDER BY key").fetchall(),
            conn.execute("SELECT * FROM sessions ORDER BY session").fetchall(),
            conn.execute("SELECT * FROM trials ORDER BY session, trial").fetchall(),
        )


def test_the_grid_is_learners_by_options_by_tasks_by_seeds():
    cfg = parse_config(CONFIG)
    assert len(cfg.sessions) == 3 * 3 * 4
    assert [s.index for s in cfg.sessions] == list(range(36))
    cells = list(dict.fromkeys(s.cell for s in cfg.sessions))
    assert cells[0] == ("archer[n_best=3]", "paper")
    assert ("power", "windy[observation_std=0.01]") in cells
    assert cfg.sessions[5].learner_options == {"n_best": 3}
    assert cfg.sessions[5].task_options == {"wind": [0.0, 1.0, 0.0], "observation_std": 0.0}
    assert all(len(c) <= 3 and len({s.cell for s in c}) == 1 for c in chunks(cfg.sessions, 3))


def test_a_stored_session_is_the_session_run_alone_with_its_seeds(tmp_path):
    store = tmp_path / "s.sqlite"
    sweep(config(), store, backend="sequential")
    cfg = parse_config(CONFIG)
    spec = cfg.sessions[10]  # archer[n_best=3] on windy, observation noise 0.01, seed 2
    assert spec.seed_index == 2 and spec.task == "windy[observation_std=0.01]"
    seeds = session_seeds(11, spec.task, 2)
    task = make_task(spec.preset, seeds.task, **spec.task_options)
    alone = run_session(task, ARCHER(task.theta0, seed=seeds.learner, n_best=3), 12)
    with ResultsStore(store) as db:
        rows = list(db.trials(10))
        session = db.sessions()[10]
        meta = db.meta()
    assert [r.theta for r in rows] == [tuple(t) for t in alone.thetas.tolist()]
    assert [r.distance for r in rows] == alone.distances.tolist()
    true = np.linalg.norm(task.noiseless(alone.thetas).feedback, axis=1)
    assert [r.true_distance for r in rows] == true.tolist()
    assert not np.array_equal(true, alone.distances)  # the noise was there
    assert meta["config_hash"] == cfg.config_hash
    key = list(seeds.learner.spawn_key)
    assert session["seed"] == {"root_seed": 11, "learner": key, "task": [*key[:2], 1]}


def test_every_learner_of_a_cell_meets_the_same_noise(tmp_path):
    store = tmp_path / "s.sqlite"
    sweep(config(), store, backend="sequential")
    with ResultsStore(store) as db:
        sessions = db.sessions()
    cells: dict = {}
    for s in sessions:
        cells.setdefault((s["task"], s["seed_index"]), set()).add(tuple(s["seed"]["task"]))
    assert all(len(streams) == 1 for streams in cells.values())  # one task stream per cell


def repr_list(values):
    return "[" + ", ".join(repr(float(v)) for v in values) + "]"


def test_serial_two_loky_workers_and_a_dask_cluster_store_identical_numbers(tmp_path):
    distributed = pytest.importorskip("distributed")
    serial, loky, dask = (
        tmp_path / "serial.sqlite",
        tmp_path / "loky.sqlite",
        tmp_path / "dask.sqlite",
    )
    sweep(config(), serial, backend="sequential")
    sweep(config(chunk_size=2), loky, backend="loky", n_jobs=2)
    with distributed.LocalCluster(
        n_workers=2,
        threads_per_worker=1,
        processes=False,
        protocol="tcp",
        host="127.0.0.1",
        dashboard_address=None,
    ) as cluster:
        sweep(config(chunk_size=5), dask, backend="dask", dask_scheduler=cluster.scheduler_address)
        toml = tmp_path / "small.toml"
        toml.write_text(SMALL_TOML)
        cli_store = tmp_path / "cli.sqlite"
        argv = ["sweep", str(toml), "--store", str(cli_store), "-q"]
        with pytest.raises(SystemExit) as done:
            main([*argv, "--dask-scheduler", cluster.scheduler_address])
        assert done.value.code == 0
    assert dump(serial) == dump(loky) == dump(dask)
    assert len(dump(serial)[2]) == 36 * 12
    sweep(load_config(toml), tmp_path / "small-serial.sqlite", backend="sequential")
    assert dump(cli_store) == dump(tmp_path / "small-serial.sqlite")


SMALL_TOML = """
name = "small"
root_seed = 3
seeds = 6
trials = 10
chunk_size = 2
[[learners]]
name = "power"
[[tasks]]
preset = "paper"
grid = { control_std = [0.0, 0.02] }
"""


def test_rerunning_an_unchanged_config_does_nothing(tmp_path):
    store = tmp_path / "s.sqlite"
    first = sweep(config(), store, backend="sequential")
    before = dump(store)
    again = sweep(config(chunk_size=7), store, backend="sequential")  # execution keys only
    assert (first.ran, again.ran, again.skipped) == (36, 0, 36)
    assert dump(store) == before


def test_a_store_of_another_config_is_refused_before_any_work(tmp_path):
    store = tmp_path / "s.sqlite"
    sweep(config(seeds=2), store, backend="sequential")
    before = dump(store)
    with pytest.raises(ValueError, match="holds another config"):
        sweep(config(seeds=3), store, backend="sequential")
    assert dump(store) == before


def test_a_partial_store_needs_resume_and_resume_completes_it_identically(tmp_path):
    full, partial = tmp_path / "full.sqlite", tmp_path / "partial.sqlite"
    sweep(config(), full, backend="sequential")
    sweep(config(), partial, backend="sequential")
    with sqlite3.connect(partial) as conn:  # lose the last 20 sessions, as a crash would
        for table in ("trials", "timings", "sessions"):
            conn.execute(f"DELETE FROM {table} WHERE session >= 16")
    with pytest.raises(ValueError, match="resume"):
        sweep(config(), partial, backend="sequential")
    outcome = sweep(config(), partial, backend="sequential", resume=True)
    assert (outcome.skipped, outcome.ran) == (16, 20)
    assert dump(partial) == dump(full)


def test_a_sweep_killed_with_sigkill_and_resumed_equals_an_uninterrupted_one(tmp_path):
    path = tmp_path / "kill.toml"
    text = (
        'name = "kill"\nroot_seed = 5\nseeds = 200\ntrials = 30\nchunk_size = 1\n'
        '[[learners]]\nname = "archer"\n[[learners]]\nname = "power"\n'
        '[[tasks]]\npreset = "paper"\noptions = { success_radius = 0.02 }\n'
    )
    path.write_text(text)  # one session per transaction: many chances to die mid-way
    killed, reference = tmp_path / "killed.sqlite", tmp_path / "reference.sqlite"
    env = {**os.environ, "PYTHONPATH": SRC}
    command = [sys.executable, "-m", "archer", "sweep", str(path), "--store", str(killed)]
    proc = subprocess.Popen([*command, "--backend", "sequential", "-q"], env=env)
    try:
        deadline = time.monotonic() + 60
        while time.monotonic() < deadline and proc.poll() is None:
            time.sleep(0.05)
            if killed.exists() and stored(killed) >= 20:
                break
        proc.send_signal(signal.SIGKILL)
    finally:
        proc.wait()
    assert proc.returncode == -signal.SIGKILL
    with sqlite3.connect(killed) as conn:
        assert conn.execute("PRAGMA integrity_check").fetchone() == ("ok",)
        done = conn.execute("SELECT count(*) FROM sessions").fetchone()[0]
        per_session = conn.execute(
            "SELECT count(*) FROM trials GROUP BY session HAVING count(*) != 30"
        ).fetchall()
    assert 20 <= done < 400, done  # killed mid-way
    assert per_session == []  # no half session
    path.write_text(text.replace("chunk_size = 1", "chunk_size = 50"))  # same config hash
    resumed = subprocess.run([*command, "--resume", "-j", "2"], env=env, capture_output=True)
    assert resumed.returncode == 0, resumed.stderr
    sweep(load_config(path), reference, backend="sequential")
    assert dump(killed) == dump(reference)


def stored(path):
    try:
        with sqlite3.connect(f"file:{path}?mode=ro", uri=True, timeout=1) as conn:
            return conn.execute("SELECT count(*) FROM sessions").fetchone()[0]
    except sqlite3.Error:
        return 0


class SingleARCHER(ARCHER):
    """ARCHER's rule without its batched runner (a subclass does not inherit it)."""

    name = "archer-single"


def test_a_registered_learner_without_batch_runner_runs_one_session_at_a_time(tmp_path):
    register_learner("archer-single", SingleARCHER, replace=True)
    data = config(learners=[{"name": "archer-single"}], tasks=[{"preset": "paper"}])
    batched = config(learners=[{"name": "archer"}], tasks=[{"preset": "paper"}])
    sweep(data, tmp_path / "a.sqlite", backend="sequential")
    sweep(batched, tmp_path / "b.sqlite", backend="sequential")
    a, b = dump(tmp_path / "a.sqlite"), dump(tmp_path / "b.sqlite")
    assert a[2] == b[2]  # same trials, the learner's name apart


def test_a_learner_registered_in_this_process_runs_in_loky_workers(tmp_path):
    register_learner("archer-single", SingleARCHER, replace=True)
    data = config(learners=[{"name": "archer-single"}], tasks=[{"preset": "paper"}], chunk_size=2)
    sweep(data, tmp_path / "loky.sqlite", backend="loky", n_jobs=2)
    sweep(data, tmp_path / "serial.sqlite", backend="sequential")
    assert dump(tmp_path / "loky.sqlite") == dump(tmp_path / "serial.sqlite")


@pytest.mark.parametrize(
    ("changes", "message"),
    [
        ({"colour": "red"}, "unknown key 'colour'"),
        ({"learners": [{"name": "archer", "gird": {}}]}, "unknown key 'gird'"),
        ({"learners": [{"name": "nope"}]}, "unknown learner 'nope'"),
        ({"tasks": [{"preset": "moon"}]}, "unknown task 'moon'"),
        ({"learners": []}, "grid is empty"),
        ({"tasks": []}, "grid is empty"),
        ({"seeds": 0}, "grid is empty"),
        ({"seeds": [1, 1]}, "twice"),
        ({"learners": [{"name": "archer", "grid": {"n_best": []}}]}, "grid.n_best"),
        ({"learners": [{"name": "archer", "options": {"n_best": 1}}]}, "n_best"),
        ({"learners": [{"name": "power", "options": {"speed": 1}}]}, "speed"),
        ({"tasks": [{"preset": "drag", "options": {"drag": -1.0}}]}, "drag"),
        ({"tasks": [{"preset": "paper", "grid": {"observation_std": [-0.1]}}]}, "observation_std"),
        (
            {"tasks": [{"preset": "paper", "options": {"gain_std": "big"}}]},
            "gain_std must be a number",
        ),
        ({"trials": 0}, "trials"),
        ({"root_seed": -1}, "root_seed"),
        ({"stop_within": "close"}, "stop_within"),
        ({"name": "../evil"}, "name"),
    ],
)
def test_bad_configs_are_rejected_naming_the_problem(tmp_path, changes, message):
    store = tmp_path / "s.sqlite"
    with pytest.raises(ValueError, match=message):
        sweep(config(**changes), store, backend="sequential")
    assert not store.exists()  # rejected before any work


def test_bad_toml_and_bad_execution_options(tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text("name = \n")
    with pytest.raises(ValueError, match=r"bad\.toml: not valid TOML"):
        load_config(bad)
    with pytest.raises(OSError, match=r"missing\.toml"):
        load_config(tmp_path / "missing.toml")
    with pytest.raises(ValueError, match="backend"):
        sweep(config(), tmp_path / "s.sqlite", backend="threads")
    with pytest.raises(ValueError, match="n_jobs"):
        sweep(config(), tmp_path / "s.sqlite", n_jobs=0)
    not_a_store = tmp_path / "notes.sqlite"
    not_a_store.write_text("hello")
    with pytest.raises(ValueError, match="not an archer results store"):
        sweep(config(), not_a_store, backend="sequential")
    assert not_a_store.read_text() == "hello"


def test_writing_a_stored_session_again_is_refused_and_overwrites_nothing(tmp_path):
    store = tmp_path / "s.sqlite"
    sweep(config(), store, backend="sequential")
    before = dump(store)
    cfg = parse_config(CONFIG)
    records = run_job(cfg.sessions[:2], 11, 12, None)
    with ResultsStore(store) as db, pytest.raises(ValueError, match="another run writing"):
        db.write(records)
    assert dump(store) == before
