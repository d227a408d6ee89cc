"""The one learner registry: shipped names, variants, the user's own learners, clear errors."""

from dataclasses import dataclass

import numpy as np
import pytest

from archer import ARCHER, PoWER
from archer.learners import CMAES, DFOLS, Learner, RobustARCHER
from archer.learners.registry import (
    import_class,
    learner_class,
    learner_entry,
    learner_names,
    make_learner,
    register_learner,
)

THETA0 = np.array([4.0, 0.3, 2.2])


def test_every_shipped_learner_builds_under_its_own_name():
    shipped = [
        "archer",
        "robust_archer",
        "power",
        "cma_es",
        "dfols",
        "pibb",
        "random_search",
        "least_squares",
    ]
    assert learner_names()[: len(shipped)] == shipped
    for name in shipped:
        learner = make_learner(name, THETA0, seed=0)
        assert learner.name == name and learner_entry(name).cls is type(learner)
        if isinstance(learner, DFOLS):
            learner.close()


def test_a_variant_is_a_class_with_fixed_options_that_call_time_options_override():
    entry = learner_entry("archer_plain")
    assert entry.cls is ARCHER and entry.options == {"tie_break": False}
    assert make_learner("archer_plain", THETA0).config.tie_break is False
    assert make_learner("archer_plain", THETA0, tie_break=True).config.tie_break is True


def test_only_a_class_with_its_own_batched_runner_is_batched():
    class Tweaked(ARCHER):
        name = "tweaked-archer"

    assert learner_entry("archer").batched and learner_entry("power").batched
    assert not learner_entry("robust_archer").batched
    entry = register_learner("tweaked-archer", Tweaked, replace=True)
    assert not entry.batched  # it inherits run_batch, but that runs ARCHER's rule, not its own


def test_registering_checks_the_name_the_class_and_the_options():
    with pytest.raises(ValueError, match="already registered"):
        register_learner("archer", ARCHER)
    with pytest.raises(ValueError, match="non-empty"):
        register_learner(" ", ARCHER)
    with pytest.raises(TypeError, match="Learner subclass"):
        register_learner("not-a-learner", dict)  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="n_best"):
        register_learner("bad-variant", ARCHER, n_best=1)
    assert "bad-variant" not in learner_names()


def test_unknown_names_list_the_registered_ones():
    with pytest.raises(ValueError, match="unknown learner 'nope'; choose one of archer, "):
        make_learner("nope", THETA0)


def test_requirements_are_reported():
    assert learner_entry("cma_es").requires == ("cma", "peers")
    assert learner_entry("dfols").requires == ("dfols", "dfols")
    assert learner_entry("cma_es").available and learner_entry("archer").available
    assert learner_entry("cma_es").cls is CMAES


@dataclass(frozen=True)
class _Cfg:
    step: float = 1.0


class UserLearner(Learner):
    Config = _Cfg
    name = "user-learner-for-tests"

    def _propose(self):
        return self.theta0 + self.config.step


def test_a_class_is_found_by_its_import_path_and_a_bad_path_says_why():
    path = f"{UserLearner.__module__}:UserLearner"
    assert learner_class("user-learner-for-tests", path) is UserLearner
    with pytest.raises(ValueError, match="cannot import learner class"):
        import_class("no_such_module_xyz:Thing")
    with pytest.raises(ValueError, match="not a Learner"):
        import_class("numpy:ndarray")
    with pytest.raises(ValueError, match="register it"):
        learner_class("never-registered")
    assert learner_class("power") is PoWER and learner_class("robust_archer") is RobustARCHER
