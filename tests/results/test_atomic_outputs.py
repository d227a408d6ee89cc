"""Figures and photos go through the one atomic writer: never over a store, never half-written."""

from __future__ import annotations

import sqlite3

import numpy as np
import pytest

from archer.reporting.figures import plot_best_so_far
from archer.results.export import atomic_write_bytes
from archer.results.store import StoreError

CURVES = [("a", np.array([[1.0, 0.5, 0.1], [1.0, 0.2, 0.01]]), 0.05)]


def test_a_figure_is_written_whole_in_the_format_of_its_suffix(tmp_path):
    png, svg = tmp_path / "f.png", tmp_path / "f.svg"
    plot_best_so_far(CURVES, png, "t")
    plot_best_so_far(CURVES, svg, "t")
    assert png.read_bytes().startswith(b"\x89PNG") and b"<svg" in svg.read_bytes()[:400]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["f.png", "f.svg"]  # no temporary


def test_a_figure_never_replaces_a_store(tmp_path):
    store = tmp_path / "results.png"  # a store under a figure's name
    sqlite3.connect(store).execute("CREATE TABLE t (x)").connection.close()
    before = store.read_bytes()
    with pytest.raises(StoreError, match="SQLite database"):
        plot_best_so_far(CURVES, store, "t")
    assert store.read_bytes() == before


def test_a_failed_write_leaves_the_old_file_and_no_temporary(tmp_path, monkeypatch):
    out = tmp_path / "shot.jpg"
    out.write_bytes(b"old")

    def full(fd):
        raise OSError(28, "No space left on device")

    monkeypatch.setattr("archer.results.export.os.fsync", full)
    with pytest.raises(OSError, match="No space left"):
        atomic_write_bytes(out, b"new")
    assert out.read_bytes() == b"old" and [p.name for p in tmp_path.iterdir()] == ["shot.jpg"]
    monkeypatch.undo()
    with pytest.raises(OSError, match=r"cannot write .*nowhere"):
        atomic_write_bytes(tmp_path / "nowhere" / "x.jpg", b"x")
