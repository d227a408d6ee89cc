"""The command's top-level handler: every remaining error kind is one line, exit 1, no traceback."""

from __future__ import annotations

import sqlite3

import pytest

import archer.cli
from archer.cli import one_line
from archer.runs.sweep import sweep

STUDY = {
    "name": "e",
    "root_seed": 1,
    "seeds": 20,
    "trials": 20,
    "learners": [{"name": "archer"}],
    "tasks": [{"preset": "paper"}],
}


@pytest.mark.parametrize(
    "error, words",
    [
        (MemoryError(), "not enough memory"),
        (RecursionError("maximum recursion depth exceeded"), "nested too deeply"),
        (sqlite3.DatabaseError("database disk image is malformed"), "malformed"),
        (FileNotFoundError(2, "No such file or directory", "x.toml"), "x.toml"),
    ],
)
def test_each_error_kind_is_one_line_and_exit_1(monkeypatch, cli, error, words):
    def failing(**kwargs):
        raise error

    monkeypatch.setattr(archer.cli, "app", failing)
    code, _, err = cli()
    assert code == 1 and err.startswith("archer: error: ") and words in err
    assert len(err.strip().splitlines()) == 1 and "Traceback" not in err


def test_an_image_library_error_is_one_line(monkeypatch, cli):
    cv2 = pytest.importorskip("cv2")

    def failing(**kwargs):
        cv2.imwrite("out.txt", __import__("numpy").zeros((2, 2), dtype="uint8"))

    monkeypatch.setattr(archer.cli, "app", failing)
    code, _, err = cli()
    assert code == 1 and "image library" in err and len(err.strip().splitlines()) == 1


def test_a_damaged_results_store_is_one_line_naming_it(tmp_path, cli):
    store = tmp_path / "s.sqlite"
    sweep(STUDY, store, backend="sequential")
    data = bytearray(store.read_bytes())
    page = 4096
    assert len(data) > 8 * page, len(data)
    data[5 * page : len(data) - page] = b"\xa5" * (len(data) - 6 * page)
    store.write_bytes(bytes(data))
    for args in (["export", str(store), str(tmp_path / "t.csv")], ["report", str(store)]):
        code, _, err = cli(*args)
        assert code == 1 and len(err.strip().splitlines()) == 1, err
        assert "malformed" in err or "not a database" in err or "damaged" in err, err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["s.sqlite"]


def test_one_line_joins_a_multi_line_message():
    assert one_line(ValueError("a\nb  c")) == "a b c"
