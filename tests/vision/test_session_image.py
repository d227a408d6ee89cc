"""``archer session record --image``: the hit of a photo goes into the journal, or nothing does."""

import cv2
import numpy as np
import pytest

from archer import Session
from archer.cli import main
from archer.vision.render import render


def _cli(capsys, *args):
    try:
        main(list(args))
        code = 0
    except SystemExit as exc:
        code = int(exc.code or 0)
    return (code, *capsys.readouterr())


def test_record_from_a_photo_stores_the_detected_hit(tmp_path, capsys):
    d = str(tmp_path)
    assert _cli(capsys, "session", "start", "bow", "--seed", "0", "--dir", d)[0] == 0
    truth = np.array([0.08, -0.05])
    photo = tmp_path / "shot1.png"
    cv2.imwrite(str(photo), render(truth, seed=1).image)
    code, out, err = _cli(capsys, "session", "record", "bow", "--image", str(photo), "--dir", d)
    assert code == 0, err
    assert "detected in" in out and "trial 2: theta" in out
    recorded = Session.open(tmp_path / "bow.archer.db").trials[0].feedback
    np.testing.assert_allclose(recorded, truth, atol=0.005)


def test_a_photo_without_an_arrow_records_nothing(tmp_path, capsys):
    d = str(tmp_path)
    _cli(capsys, "session", "start", "bow", "--seed", "0", "--dir", d)
    journal = tmp_path / "bow.archer.db"
    before = journal.read_bytes()
    photo = tmp_path / "empty.png"
    cv2.imwrite(str(photo), render(None, seed=2).image)
    code, _, err = _cli(capsys, "session", "record", "bow", "--image", str(photo), "--dir", d)
    assert code == 1 and len(err.strip().splitlines()) == 1 and "Traceback" not in err
    assert journal.read_bytes() == before
    assert len(Session.open(journal).trials) == 0


@pytest.mark.parametrize("args", [[], ["--hit", "0.1", "0.2", "--image", "x.png"]])
def test_exactly_one_of_hit_and_image(tmp_path, capsys, args):
    d = str(tmp_path)
    _cli(capsys, "session", "start", "bow", "--seed", "0", "--dir", d)
    code, _, err = _cli(capsys, "session", "record", "bow", *args, "--dir", d)
    assert code == 1 and "exactly one" in err
