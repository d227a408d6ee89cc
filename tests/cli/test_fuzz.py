"""Fuzz: the writing commands never print a traceback, and a refused command changes no file."""

from __future__ import annotations

import shutil
import tempfile
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from archer import Session
from archer.cli import main

STUDY = """name = "f"
root_seed = {root_seed}
seeds = {seeds}
trials = {trials}
[[learners]]
name = {learner}
options = {{ {option} = {value} }}
[[tasks]]
preset = "paper"
"""
NUMBERS = st.sampled_from(
    ["0", "1", "2", "-1", "1e300", "-1e300", "nan", "inf", "3.5", "abc", "", "99999999999999999999"]
)
TOML_VALUES = st.sampled_from(
    ['"false"', '"no"', "true", "0", "-1", "1e300", "nan", '"0.5"', "[1, 2]", "{ a = 1 }", '"x"']
)
PATHS = st.sampled_from(
    ["g.sqlite", "u.archer.db", "ex.toml", "link.csv", "missing/x.csv", "sub", "new.csv", "."]
)
SETTINGS = settings(
    max_examples=10, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture]
)


@pytest.fixture(scope="module")
def template(tmp_path_factory):
    folder = tmp_path_factory.mktemp("fuzz")
    (folder / "ex.toml").write_text(
        STUDY.format(root_seed=1, seeds=2, trials=3, learner='"archer"', option="n_best", value=3)
    )
    assert (
        _run(folder, "sweep", "ex.toml", "--store", "g.sqlite", "--backend", "sequential")[0] == 0
    )
    with Session.create(folder / "u.archer.db", seed=1) as s:
        s.record([0.1, 0.2])
    (folder / "sub").mkdir()
    (folder / "link.csv").symlink_to("g.sqlite")
    return folder


def _run(folder: Path, *args: str) -> tuple[int, str]:
    import contextlib
    import io
    import os

    err = io.StringIO()
    here = os.getcwd()
    os.chdir(folder)
    try:
        with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
            try:
                main(list(args))
                code = 0
            except SystemExit as exc:
                code = exc.code if isinstance(exc.code, int) else 1
    finally:
        os.chdir(here)
    return code, err.getvalue()


def _files(folder: Path) -> dict[str, bytes]:
    return {
        p.name: p.read_bytes()
        for p in folder.iterdir()
        if p.is_file() and not p.is_symlink() and p.name in ("g.sqlite", "u.archer.db", "ex.toml")
    }


def _check(template: Path, tmp_path: Path, args: list[str], config: str | None = None) -> None:
    folder = Path(tempfile.mkdtemp(dir=tmp_path))
    shutil.copytree(template, folder, symlinks=True, dirs_exist_ok=True)
    if config is not None:
        (folder / "fuzz.toml").write_text(config)
    before = _files(folder)
    code, err = _run(folder, *args)
    assert "Traceback" not in err, err
    assert code in (0, 1, 2), (args, code, err)
    if code != 0:
        lines = [line for line in err.splitlines() if line.strip()]
        assert len(lines) == 1 and lines[0].startswith("archer: error: "), (args, err)
        assert _files(folder) == before, args  # a refused command changes no file


@SETTINGS
@given(out=PATHS, store=PATHS, jobs=NUMBERS)
def test_sweep_and_export_arguments(template, tmp_path, out, store, jobs):
    _check(template, tmp_path, ["export", store, out])
    _check(
        template,
        tmp_path,
        ["sweep", "ex.toml", "--store", store, "--csv", out, "-j", jobs, "--backend", "sequential"],
    )


@SETTINGS
@given(x=NUMBERS, y=NUMBERS, trial=NUMBERS, out=PATHS)
def test_session_record_and_export_arguments(template, tmp_path, x, y, trial, out):
    _check(template, tmp_path, ["session", "record", "u", "--hit", x, y, "--trial", trial])
    _check(template, tmp_path, ["session", "record", "u", "--hit", x, y])
    _check(template, tmp_path, ["session", "export", "u", "--csv", out])


@SETTINGS
@given(
    root_seed=NUMBERS,
    seeds=NUMBERS,
    trials=NUMBERS,
    learner=st.sampled_from(['"archer"', '"power"', '"nope"', "1"]),
    option=st.sampled_from(["tie_break", "n_best", "warmup_std", "foo", "adapt_variance"]),
    value=TOML_VALUES,
    store=PATHS,
)
def test_sweep_config_files(
    template, tmp_path, root_seed, seeds, trials, learner, option, value, store
):
    config = STUDY.format(
        root_seed=root_seed or "1",
        seeds=seeds or "1",
        trials=trials or "1",
        learner=learner,
        option=option,
        value=value,
    )
    args = ["sweep", "fuzz.toml", "--store", store, "--backend", "sequential", "-q"]
    _check(template, tmp_path, args, config)
