"""Hyper-parameters are typed the same way from Python, ``--option`` and TOML."""

from __future__ import annotations

import pytest

from archer import ARCHER, PoWER, Session, run_session
from archer.learners import PoWERConfig
from archer.runs.sweep import sweep
from archer.tasks import make_task

THETA0 = [4.0, 0.3, 2.2]


def _tie_breaks(**options):
    result = run_session(make_task("paper", seed=0), ARCHER(THETA0, seed=0, **options), 60)
    return result.counters.get("tie_breaks", 0)


@pytest.mark.parametrize("text, value", [("false", False), ("FALSE", False), ("True", True)])
def test_boolean_text_is_a_boolean(text, value):
    assert ARCHER(THETA0, seed=0, tie_break=text).config.tie_break is value
    assert PoWER(THETA0, seed=0, adapt_variance=text).config.adapt_variance is value
    assert _tie_breaks(tie_break=text) == _tie_breaks(tie_break=value)
    assert _tie_breaks(tie_break=True) > 0  # the comparison above can fail


@pytest.mark.parametrize(
    "field, value, expected",
    [
        ("tie_break", "no", "boolean"),
        ("tie_break", 1, "boolean"),
        ("clean_first_trial", "yes", "boolean"),
        ("n_best", "three", "integer"),
        ("n_best", 3.5, "integer"),
        ("n_best", True, "integer"),
        ("warmup_std", "half", "number"),
        ("warmup_std", [0.5], "number"),
    ],
)
def test_other_values_are_refused_naming_field_value_and_type(field, value, expected):
    with pytest.raises(TypeError, match=f"ARCHERConfig.{field} must be an? {expected}.*, got "):
        ARCHER(THETA0, **{field: value})


def test_numeric_text_is_a_number_and_tuples_convert():
    from archer.learners.options import make_config

    learner = ARCHER(THETA0, seed=0, warmup_std="0.5", n_best="4")
    assert learner.config.warmup_std == 0.5 and learner.config.n_best == 4
    config = make_config(PoWERConfig, {"variance_clip": "0.1, 3"})
    assert config.variance_clip == (0.1, 3.0)
    assert make_config(PoWERConfig, {"variance_clip": [0.1, 3]}).variance_clip == (0.1, 3.0)
    with pytest.raises(TypeError, match=r"variance_clip must have 2 values"):
        PoWER(THETA0, variance_clip=[0.1, 2, 3])


def test_an_unknown_field_lists_the_valid_ones():
    with pytest.raises(TypeError, match=r"ARCHERConfig has no field 'foo'; valid fields: n_best, "):
        ARCHER(THETA0, foo=1)


def test_session_option_text_is_typed(tmp_path, cli):
    code, _, err = cli(
        "session",
        "start",
        "a",
        "--dir",
        str(tmp_path),
        "--learner",
        "archer",
        "--option",
        "tie_break=false",
        "--option",
        "warmup_std=0.25",
        "--seed",
        "1",
    )
    assert code == 0, err
    with Session.open(tmp_path / "a.archer.db") as s:
        assert s.config["options"]["tie_break"] is False
        assert s.config["options"]["warmup_std"] == 0.25
    code, _, err = cli(
        "session", "start", "b", "--dir", str(tmp_path), "--learner=archer", "--option=tie_break=no"
    )
    assert code == 1 and "ARCHERConfig.tie_break must be a boolean (true or false), got 'no'" in err
    code, _, err = cli(
        "session", "start", "c", "--dir", str(tmp_path), "--learner=archer", "--option=foo=1"
    )
    assert code == 1 and "valid fields: n_best, warmup" in err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a.archer.db"]


def _study(options):
    return {
        "name": "o",
        "root_seed": 1,
        "seeds": 2,
        "trials": 40,
        "learners": [{"name": "archer", "options": options}],
        "tasks": [{"preset": "paper"}],
    }


def test_toml_options_are_typed_in_a_sweep(tmp_path):
    from archer.results.store import open_results

    stores = {}
    for key, value in (("text", "false"), ("bool", False), ("on", True)):
        stores[key] = tmp_path / f"{key}.sqlite"
        sweep(_study({"tie_break": value}), stores[key], backend="sequential")

    def counts(path):
        with open_results(path) as db:
            return [s["counters"].get("tie_breaks", 0) for s in db.sessions()]

    assert counts(stores["text"]) == counts(stores["bool"])
    assert sum(counts(stores["on"])) > 0
    with pytest.raises(ValueError, match=r"tie_break must be a boolean .* got 'no'"):
        sweep(_study({"tie_break": "no"}), tmp_path / "no.sqlite", backend="sequential")
    assert not (tmp_path / "no.sqlite").exists()


def _config_classes():
    from archer.learners.registry import learner_entry, learner_names

    return sorted({learner_entry(n).cls.Config for n in learner_names()}, key=lambda c: c.__name__)


@pytest.mark.parametrize("config_cls", _config_classes(), ids=lambda c: c.__name__)
def test_a_config_built_directly_refuses_text_and_wrong_types(config_cls):
    """Only make_config reads text: ``ARCHERConfig(tie_break="false")`` is refused, not on."""
    import dataclasses
    import typing

    hints = typing.get_type_hints(config_cls)
    for field in dataclasses.fields(config_cls):
        kind = hints[field.name]
        if kind in (bool, int, float):
            text = {bool: "false", int: "3", float: "0.5"}[kind]
            with pytest.raises(TypeError, match=f"{config_cls.__name__}.{field.name} must be"):
                config_cls(**{field.name: text})
        if kind is bool:
            with pytest.raises(TypeError, match="must be a boolean"):
                config_cls(**{field.name: 1})
    default = config_cls()
    assert config_cls(**dataclasses.asdict(default)) == default
