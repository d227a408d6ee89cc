"""``archer vision ...`` end to end: render → calibrate → detect (with --show), demo, errors."""

import os
import re
import subprocess
import sys
from pathlib import Path

import cv2
import numpy as np
import pytest

from archer.cli import main

SRC = str(Path(__file__).resolve().parents[2] / "src")


def run(capsys, *args):
    with pytest.raises(SystemExit) as info:
        main(["vision", *args])
    out = capsys.readouterr()
    return info.value.code, out.out, out.err


def test_render_calibrate_detect_round_trip(tmp_path, capsys):
    code, out, _ = run(capsys, "render", str(tmp_path), "--count", "3", "--seed", "4")
    assert code in (0, None)
    photos = sorted(tmp_path.glob("shot_*.jpg"))
    assert len(photos) == 3 and all(p.with_name(p.stem + ".labels.png").is_file() for p in photos)
    # photo 2: in photo 1 the shaft hides half the tip, which the detector refuses to guess
    truth = [float(x) for x in re.findall(r"[+-]\d\.\d{4}", out.splitlines()[1])]

    model = tmp_path / "colours.json"
    code, out, _ = run(
        capsys, "calibrate", *map(str, photos), "--out", str(model), "--max-pixels", "400"
    )
    assert code in (0, None) and model.is_file() and "tip" in out

    show = tmp_path / "annotated.png"
    code, out, _ = run(capsys, "detect", str(photos[1]), "--model", str(model), "--show", str(show))
    assert code in (0, 2)  # 2: printed but flagged as low confidence
    hit = [float(x) for x in re.findall(r"[+-]\d\.\d{4}", out)[:2]]
    np.testing.assert_allclose(hit, truth, atol=0.01)
    annotated = cv2.imread(str(show))
    assert annotated is not None and annotated.shape == cv2.imread(str(photos[0])).shape


def test_detect_prints_the_hit_with_the_shipped_model(tmp_path, capsys):
    from archer.vision.render import render

    cv2.imwrite(str(tmp_path / "a.png"), render([0.1, -0.05], seed=2).image)
    code, out, _ = run(capsys, "detect", str(tmp_path / "a.png"))
    assert code == 0
    lat, ver = (
        float(x) for x in re.findall(r"lateral ([+-]\d\.\d+) m, vertical ([+-]\d\.\d+)", out)[0]
    )
    assert abs(lat - 0.1) < 0.005 and abs(ver + 0.05) < 0.005, out


@pytest.mark.parametrize(
    ("content", "message"),
    [
        (b"", "is empty"),
        (b"hello", "not an image"),
        ("grey", "blank"),
        ("black", "all black"),
        ("wall", "no archery face"),
        ("noarrow", "no arrow on the face"),
    ],
)
def test_bad_inputs_give_one_line_and_exit_code_1(tmp_path, capsys, content, message):
    from archer.vision.render import Scene, render

    path = tmp_path / "x.png"
    if isinstance(content, bytes):
        path.write_bytes(content)
    else:
        image = {
            "grey": lambda: np.full((480, 640, 3), 128, np.uint8),
            "black": lambda: np.zeros((480, 640, 3), np.uint8),
            "wall": lambda: render(None, scene=Scene(face_diameter=0.002), seed=0).image,
            "noarrow": lambda: render(None, seed=0).image,
        }[content]()
        cv2.imwrite(str(path), image)
    code, out, err = run(capsys, "detect", str(path))
    assert code == 1 and out == ""
    assert err.count("\n") == 1 and message in err and err.startswith("archer: error:")


def test_a_subprocess_shows_no_traceback(tmp_path):
    (tmp_path / "x.jpg").write_text("not an image")
    env = {**os.environ, "PYTHONPATH": SRC}
    env.pop("ARCHER_DEBUG", None)
    proc = subprocess.run(
        [sys.executable, "-m", "archer", "vision", "detect", str(tmp_path / "x.jpg")],
        capture_output=True,
        text=True,
        env=env,
    )
    assert proc.returncode == 1 and "Traceback" not in proc.stderr
    assert "not an image" in proc.stderr


def test_demo_runs_a_short_session(tmp_path, capsys):
    code, out, _ = run(capsys, "demo", "--trials", "3", "--seed", "0", "--save-dir", str(tmp_path))
    assert code in (0, None)
    assert len(list(tmp_path.glob("shot_*.jpg"))) == 3
    assert out.count("\n") >= 5 and "stopped:" in out


def test_demo_runs_the_recommended_learner_unless_told_another(capsys):
    default = run(capsys, "demo", "--trials", "2", "--seed", "1")[1]
    robust = run(capsys, "demo", "--trials", "2", "--seed", "1", "--learner", "robust_archer")[1]
    published = run(capsys, "demo", "--trials", "2", "--seed", "1", "--learner", "archer")[1]
    assert default == robust and published != robust
    code, _, err = run(capsys, "demo", "--trials", "2", "--learner", "nope")
    assert code == 1 and "unknown learner 'nope'" in err


def test_without_opencv_the_error_names_the_extra():
    env = {**os.environ, "PYTHONPATH": SRC}
    block = "import sys; sys.modules['cv2'] = None; "
    proc = subprocess.run(
        [sys.executable, "-c", block + "import archer.vision"],
        capture_output=True,
        text=True,
        env=env,
    )
    assert proc.returncode != 0 and 'pip install "archer[vision]"' in proc.stderr
    proc = subprocess.run(
        [sys.executable, "-c", block + "from archer.cli import main; main(['vision', 'demo'])"],
        capture_output=True,
        text=True,
        env=env,
    )
    assert proc.returncode == 1 and "Traceback" not in proc.stderr
    assert 'pip install "archer[vision]"' in proc.stderr


def test_outputs_never_replace_a_store_and_leave_no_temporary(tmp_path, capsys):
    """Photos, labels, truth, models and annotated images go through the atomic writer."""
    import sqlite3

    store = tmp_path / "shot_001.jpg"  # an SQLite file where the first photo would go
    sqlite3.connect(store).execute("CREATE TABLE t (x)").connection.close()
    before = store.read_bytes()
    code, _, err = run(capsys, "render", str(tmp_path), "--count", "1", "--seed", "4")
    assert code == 1 and "SQLite database" in err and len(err.strip().splitlines()) == 1
    assert store.read_bytes() == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["shot_001.jpg"]
    (out := tmp_path / "ok").mkdir()
    run(capsys, "render", str(out), "--count", "1", "--seed", "4")
    code, _, err = run(capsys, "detect", str(out / "shot_001.jpg"), "--show", str(out / "a.txt"))
    assert code == 1 and "cannot write" in err and "a.txt" in err
    assert not any(p.name.startswith(".") for p in out.iterdir())
