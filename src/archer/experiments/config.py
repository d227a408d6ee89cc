"""Sweep configs: a TOML file (or a dict) that names a grid of learners, task variants and seeds.

Layout (README "Running sweeps", examples/sweep.toml)::

    name = "demo"            # the store's default name: archer-results/demo.sqlite
    root_seed = 2026         # every session's streams come from SeedSequence(root_seed, ...)
    seeds = 20               # N (seed indices 0..N−1) or an explicit list of indices
    trials = 60
    stop_within = 0.05       # optional: stop a session at the first trial this close
    chunk_size = 64          # optional: sessions per job (does not change any number)

    [[learners]]             # one table per learner; ``options`` fixed, ``grid`` values are lists
    name = "archer"
    grid = { n_best = [3, 5] }

    [[tasks]]                # one table per task variant, the same way
    variant = "drag"
    options = { drag = 0.03, wind = [0.0, 1.5, 0.0] }
    grid = { observation_std = [0.0, 0.01] }

The grid is learners × their option grids × tasks × their option grids × seeds. Session i's
learner stream is ``SeedSequence(root_seed, spawn_key=(seed_index, 0))`` and its task (noise)
stream ``SeedSequence(root_seed, spawn_key=(seed_index, 1))``: they depend only on the seed
index, never on worker count, backend or order, and every cell sees the same streams for the
same seed index (common random numbers, so cells are compared on paired sessions).
"""

from __future__ import annotations

import hashlib
import itertools
import json
import sys
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from archer.experiments.registry import LEARNERS, TASKS, make_learner, make_task

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover - Python 3.10
    try:
        import tomli as tomllib
    except ImportError as exc:
        raise ImportError("reading sweep configs on Python 3.10 needs: pip install tomli") from exc

TOP_KEYS = {
    "name",
    "root_seed",
    "seeds",
    "trials",
    "stop_within",
    "chunk_size",
    "learners",
    "tasks",
}
LEARNER_KEYS = {"name", "label", "options", "grid"}
TASK_KEYS = {"variant", "label", "options", "grid"}


@dataclass(frozen=True)
class SessionSpec:
    """One session of the grid.

    Attributes:
        index: its position in the grid, its key in the store.
        learner: the learner's label (with the grid values, e.g. ``archer[n_best=5]``).
        learner_name: its registry name.
        learner_options: every option passed to the learner factory.
        task: the task's label (with its grid values).
        variant: the task variant's registry name.
        task_options: every option passed to the task factory.
        seed_index: which seed of the grid.
    """

    index: int
    learner: str
    learner_name: str
    learner_options: dict[str, Any]
    task: str
    variant: str
    task_options: dict[str, Any]
    seed_index: int

    @property
    def cell(self) -> tuple[str, str]:
        """(learner label, task label): sessions of one cell differ only in their seed."""
        return self.learner, self.task


@dataclass(frozen=True)
class SweepConfig:
    """A validated sweep config.

    Attributes:
        name: the sweep's name (the default store is ``archer-results/NAME.sqlite``).
        root_seed: the root of every session's ``SeedSequence``.
        trials: the budget of each session.
        stop_within: stop a session at the first trial this close to the target, or ``None``.
        chunk_size: sessions per job; it changes no number (the batch runners are bit-identical).
        normalised: the config as plain data with defaults filled in, for the store; without
            ``chunk_size``, which only says how the work is split.
        config_hash: SHA-256 of ``normalised`` (canonical JSON).
        sessions: the whole grid, in order.
    """

    name: str
    root_seed: int
    trials: int
    stop_within: float | None
    chunk_size: int
    normalised: dict[str, Any]
    config_hash: str
    sessions: tuple[SessionSpec, ...]

    def learner_seed(self, seed_index: int) -> np.random.SeedSequence:
        """The learner's stream of seed index ``seed_index``."""
        return learner_seed(self.root_seed, seed_index)

    def task_seed(self, seed_index: int) -> np.random.SeedSequence:
        """The task's (noise) stream of seed index ``seed_index``."""
        return task_seed(self.root_seed, seed_index)


def learner_seed(root_seed: int, seed_index: int) -> np.random.SeedSequence:
    """``SeedSequence(root_seed, spawn_key=(seed_index, 0))``: a session's learner stream."""
    return np.random.SeedSequence(root_seed, spawn_key=(seed_index, 0))


def task_seed(root_seed: int, seed_index: int) -> np.random.SeedSequence:
    """``SeedSequence(root_seed, spawn_key=(seed_index, 1))``: a session's task stream."""
    return np.random.SeedSequence(root_seed, spawn_key=(seed_index, 1))


def load_config(path: str | Path) -> SweepConfig:
    """Read and validate a TOML sweep config; the name defaults to the file's stem.

    Raises:
        OSError: the file cannot be read.
        ValueError: bad TOML, an unknown key, an unknown learner or task, an empty grid or an
            option a learner or task rejects, each named with the file.
    """
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except OSError as exc:
        raise OSError(f"cannot read sweep config {str(path)!r}: {exc.strerror or exc}") from exc
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ValueError(f"{path}: not valid TOML: {exc}") from exc
    data.setdefault("name", path.stem)
    return parse_config(data, source=str(path))


def parse_config(data: Mapping[str, Any], source: str = "config") -> SweepConfig:
    """Validate a config given as a dict (the TOML layout of the module docstring)."""
    where = f"{source}:"
    if not isinstance(data, Mapping):
        raise ValueError(f"{where} a sweep config must be a table (a dict), got {data!r}")
    _known(data, TOP_KEYS, where)
    name = data.get("name")
    if not isinstance(name, str) or not name or "/" in name or name.startswith("."):
        raise ValueError(f"{where} name must be a plain non-empty string, got {name!r}")
    root_seed = _integer(data.get("root_seed"), "root_seed", where)
    seeds = _seeds(data.get("seeds"), where)
    trials = _integer(data.get("trials", 60), "trials", where, minimum=1)
    stop_within = data.get("stop_within")
    if stop_within is not None and not (_number(stop_within) and stop_within > 0):
        raise ValueError(f"{where} stop_within must be a positive number, got {stop_within!r}")
    chunk_size = _integer(data.get("chunk_size", 64), "chunk_size", where, minimum=1)
    learners = [
        _entry(e, LEARNER_KEYS, "name", f"{where} [[learners]] #{i + 1}")
        for i, e in enumerate(_tables(data, "learners", where))
    ]
    tasks = [
        _entry(e, TASK_KEYS, "variant", f"{where} [[tasks]] #{i + 1}")
        for i, e in enumerate(_tables(data, "tasks", where))
    ]
    normalised = {
        "name": name,
        "root_seed": root_seed,
        "seeds": seeds,
        "trials": trials,
        "stop_within": stop_within,
        "learners": learners,
        "tasks": tasks,
    }
    digest = hashlib.sha256(json.dumps(normalised, sort_keys=True).encode()).hexdigest()
    specs = _grid(learners, tasks, seeds, root_seed, where)
    return SweepConfig(
        name, root_seed, trials, stop_within, chunk_size, normalised, digest, sessions=specs
    )


def _grid(
    learners: list[dict[str, Any]],
    tasks: list[dict[str, Any]],
    seeds: list[int],
    root_seed: int,
    where: str,
) -> tuple[SessionSpec, ...]:
    """Expand the grid and build every learner and task once, so bad options fail before work."""
    task_cells = []
    for entry in tasks:
        for label, options in _combinations(entry):
            try:
                task = make_task(entry["variant"], task_seed(root_seed, 0), options)
            except (TypeError, ValueError) as exc:
                raise ValueError(f"{where} task {label!r}: {exc}") from exc
            theta0 = getattr(task, "theta0", None)
            if theta0 is None:
                raise ValueError(f"{where} task {label!r} has no theta0 to start the learners from")
            task_cells.append((label, entry["variant"], options, theta0))
    learner_cells = []
    for entry in learners:
        for label, options in _combinations(entry):
            for _, _, _, theta0 in task_cells:
                try:
                    make_learner(entry["name"], theta0, learner_seed(root_seed, 0), options)
                except (TypeError, ValueError) as exc:
                    raise ValueError(f"{where} learner {label!r}: {exc}") from exc
            learner_cells.append((label, entry["name"], options))
    labels = [(lc[0], tc[0]) for lc in learner_cells for tc in task_cells]
    if len(set(labels)) != len(labels):
        raise ValueError(f"{where} two grid cells share a label; give the entries distinct labels")
    specs: list[SessionSpec] = []
    for (l_label, l_name, l_opts), (t_label, variant, t_opts, _), seed in itertools.product(
        learner_cells, task_cells, seeds
    ):
        specs.append(
            SessionSpec(len(specs), l_label, l_name, l_opts, t_label, variant, t_opts, seed)
        )
    return tuple(specs)


def _combinations(entry: dict[str, Any]) -> list[tuple[str, dict[str, Any]]]:
    """(label, options) for each point of the entry's grid, grid keys in sorted order."""
    keys = sorted(entry["grid"])
    out = []
    for values in itertools.product(*(entry["grid"][k] for k in keys)):
        point = dict(zip(keys, values, strict=True))
        label = entry["label"]
        if point:
            label += "[" + ",".join(f"{k}={_show(v)}" for k, v in point.items()) + "]"
        out.append((label, {**entry["options"], **point}))
    return out


def _show(value: Any) -> str:
    return json.dumps(value, separators=(",", ":"))


def _entry(entry: Any, allowed: set[str], key: str, where: str) -> dict[str, Any]:
    if not isinstance(entry, Mapping):
        raise ValueError(f"{where} must be a table, got {entry!r}")
    _known(entry, allowed, where)
    name = entry.get(key)
    table = LEARNERS if key == "name" else TASKS
    what = "learner" if key == "name" else "task variant"
    if not isinstance(name, str) or name not in table:
        raise ValueError(f"{where}: unknown {what} {name!r}; known: {', '.join(sorted(table))}")
    options = entry.get("options", {})
    grid = entry.get("grid", {})
    for part, value in (("options", options), ("grid", grid)):
        if not isinstance(value, Mapping):
            raise ValueError(f"{where} {part} must be a table, got {value!r}")
    for option, values in grid.items():
        if not isinstance(values, list) or not values:
            raise ValueError(f"{where} grid.{option} must be a non-empty list, got {values!r}")
        if option in options:
            raise ValueError(f"{where} {option!r} is both in options and in grid")
    label = entry.get("label", name)
    if not isinstance(label, str) or not label:
        raise ValueError(f"{where} label must be a non-empty string, got {label!r}")
    return {key: name, "label": label, "options": dict(options), "grid": dict(grid)}


def _tables(data: Mapping[str, Any], key: str, where: str) -> list[Any]:
    entries = data.get(key)
    if not isinstance(entries, list) or not entries:
        raise ValueError(f"{where} the grid is empty: add at least one [[{key}]] table")
    return entries


def _seeds(value: Any, where: str) -> list[int]:
    if isinstance(value, int) and not isinstance(value, bool):
        if value < 1:
            raise ValueError(f"{where} the grid is empty: seeds must be at least 1, got {value}")
        return list(range(value))
    if isinstance(value, list) and value:
        seeds = [_integer(v, "seeds[]", where) for v in value]
        if len(set(seeds)) != len(seeds):
            raise ValueError(f"{where} seeds lists an index twice: {value}")
        return seeds
    raise ValueError(
        f"{where} seeds must be a count ≥ 1 or a non-empty list of indices, got {value!r}"
    )


def _integer(value: Any, name: str, where: str, minimum: int = 0) -> int:
    if isinstance(value, bool) or not isinstance(value, int) or value < minimum:
        raise ValueError(f"{where} {name} must be an integer ≥ {minimum}, got {value!r}")
    return value


def _number(value: Any) -> bool:
    return isinstance(value, int | float) and not isinstance(value, bool) and np.isfinite(value)


def _known(data: Mapping[str, Any], allowed: set[str], where: str) -> None:
    unknown = sorted(set(data) - allowed)
    if unknown:
        raise ValueError(
            f"{where} unknown key {unknown[0]!r}; expected one of {', '.join(sorted(allowed))}"
        )
