"""The studies archer ships: TOML configs run by the one engine (:func:`archer.runs.sweep.sweep`).

========== ===================================================== ====================
study      what it runs                                          command
========== ===================================================== ====================
paper      PoWER and ARCHER on the paper's task, 40 × 60 [CE §4.1] ``archer reproduce``
benchmark  every learner on eight archery scenarios, 1,000 × 60  ``archer benchmark``
nsweep     ARCHER's N × observation noise × drag, 300 × 60       ``archer n-sweep``
general    vector learners beyond archery, 29 tasks, 10 × 200    ``bench_general.py``
general_   20 held-out MGH problems, no rule tuned on them,      ``bench_general.py
heldout    10 × 200                                              --study general_heldout``
========== ===================================================== ====================

:func:`load_study` returns a study as a dict in the config layout (:mod:`archer.runs.grid`), so a
command can change its size or pick some of its learners and tasks before it runs.
"""

from __future__ import annotations

from collections.abc import Sequence
from importlib import resources
from typing import Any

from archer.runs.grid import loads_toml

STUDIES = ("paper", "benchmark", "nsweep", "general", "general_heldout")


def load_study(name: str) -> dict[str, Any]:
    """The shipped study ``name`` as a config dict."""
    if name not in STUDIES:
        raise ValueError(f"unknown study {name!r}; choose one of {', '.join(STUDIES)}")
    raw = resources.files(__package__).joinpath(f"{name}.toml").read_bytes()
    return loads_toml(raw, f"study {name!r}")


def select(
    config: dict[str, Any],
    *,
    learners: Sequence[str] = (),
    tasks: Sequence[str] = (),
) -> dict[str, Any]:
    """Keep only the named learners and tasks, if any are named.

    A learner is kept when its ``name`` or its ``label`` is named (``"dfols"`` keeps every
    DFO-LS entry, ``"dfols_own_rhobeg"`` the one with that label); a task by its ``preset`` or
    its ``label``.

    Raises:
        ValueError: a name that is not in the study, listing the study's names and labels.
    """
    out = dict(config)
    for key, field, wanted in (("learners", "name", learners), ("tasks", "preset", tasks)):
        if not wanted:
            continue
        known = list(
            dict.fromkeys(n for entry in config[key] for n in sorted(_names(entry, field)))
        )
        unknown = [w for w in wanted if w not in known]
        if unknown:
            raise ValueError(
                f"study {config['name']!r} has no {key[:-1]} {unknown[0]!r}; "
                f"choose from {', '.join(known)}"
            )
        out[key] = [entry for entry in config[key] if _names(entry, field) & set(wanted)]
    return out


def _names(entry: dict[str, Any], field: str) -> set[str]:
    """What an entry answers to: its ``field`` (``name`` or ``preset``) and its label."""
    return {entry[field], entry.get("label", entry[field])}
