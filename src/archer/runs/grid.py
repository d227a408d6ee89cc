"""Study configs: a TOML file (or a dict) that names a grid of learners, tasks and seeds.

Layout (``examples/sweep.toml``; the shipped studies are in :mod:`archer.studies`)::

    name = "demo"            # the store's default name: archer-results/demo.sqlite
    description = "..."      # optional, one line for reports
    root_seed = 2026         # every session's streams come from it (archer.runs.seeds)
    seeds = 20               # N (session indices 0..N−1) or an explicit list of indices
    trials = 60
    stop_within = 0.05       # optional: stop a session at the first trial this close
    chunk_size = 64          # optional: sessions per job (does not change any number)

    [[learners]]             # one table per learner; ``options`` fixed, ``grid`` values are lists
    name = "archer"          # a name of the learner registry (archer.learners.registry)
    grid = { n_best = [3, 5] }

    [[tasks]]                # one table per task, the same way
    preset = "drag"          # a name of the task presets (archer.tasks.presets)
    options = { drag = 0.03, wind = [0.0, 1.5, 0.0] }
    grid = { observation_std = [0.0, 0.01] }

The grid is learners × their option grids × tasks × their option grids × seeds. Session s of a
task cell draws its streams by the one seeding rule (:mod:`archer.runs.seeds`): the same for
every learner of the cell, and independent of worker count, backend and order.
"""

from __future__ import annotations

import hashlib
import itertools
import json
import math
import sys
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from archer._validation import short
from archer.learners.registry import LearnerEntry, learner_entry, learner_names
from archer.runs.seeds import session_seeds
from archer.tasks.presets import TaskPreset, task_names, task_preset

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover - Python 3.10
    try:
        import tomli as tomllib
    except ImportError as exc:
        raise ImportError("reading sweep configs on Python 3.10 needs: pip install tomli") from exc

TOP_KEYS = {
    "name",
    "description",
    "root_seed",
    "seeds",
    "trials",
    "stop_within",
    "chunk_size",
    "learners",
    "tasks",
}
MAX_TRIALS = 1_000_000
"""The most trials one session may have: every trial is held in memory and stored."""
MAX_SESSIONS = 1_000_000
"""The most sessions one study may plan (each is a row of the store, and planned in memory)."""
MAX_CELLS = 10_000
"""The most (learner cell, task cell) pairs; each is built once before any work."""
LEARNER_KEYS = {"name", "label", "options", "grid"}
TASK_KEYS = {"preset", "label", "options", "grid"}


@dataclass(frozen=True)
class SessionSpec:
    """One session of the grid.

    Attributes:
        index: its position in the grid, its key in the store.
        learner: the learner's label (with the grid values, e.g. ``archer[n_best=5]``).
        learner_name: its registry name.
        learner_options: the options the config gives the learner (on top of its entry's).
        task: the task's label (with its grid values): the cell of the seeding rule.
        preset: the task preset's name.
        task_options: the options the config gives the task (on top of the preset's).
        seed_index: which session of the cell (the session of the seeding rule).
        entry: the learner's registry entry (it travels to the workers with the spec).
        task_preset: the task's preset (likewise).
    """

    index: int
    learner: str
    learner_name: str
    learner_options: dict[str, Any]
    task: str
    preset: str
    task_options: dict[str, Any]
    seed_index: int
    entry: LearnerEntry
    task_preset: TaskPreset

    @property
    def cell(self) -> tuple[str, str]:
        """(learner label, task label): sessions of one cell differ only in their seed."""
        return self.learner, self.task


@dataclass(frozen=True)
class StudyConfig:
    """A validated sweep config.

    Attributes:
        name: the study's name (the default store is ``archer-results/NAME.sqlite``).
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


def read_config(path: str | Path) -> dict[str, Any]:
    """Read a TOML study config as a dict; its name defaults to the file's stem.

    Raises:
        OSError: the file cannot be read.
        ValueError: the file is not valid UTF-8 TOML (the message names the file).
    """
    path = Path(path)
    try:
        raw = path.read_bytes()
    except OSError as exc:
        raise OSError(f"cannot read config {str(path)!r}: {exc.strerror or exc}") from exc
    data = loads_toml(raw, str(path))
    data.setdefault("name", path.stem)
    return data


def loads_toml(raw: bytes | str, source: str) -> dict[str, Any]:
    """Parse TOML text; a bad encoding or syntax raises ``ValueError`` naming ``source``."""
    try:
        text = raw.decode("utf-8") if isinstance(raw, bytes) else raw
        data: dict[str, Any] = tomllib.loads(text)
    except UnicodeDecodeError as exc:
        raise ValueError(f"{source}: not UTF-8 text ({exc.reason} at byte {exc.start})") from exc
    except tomllib.TOMLDecodeError as exc:
        raise ValueError(f"{source}: not valid TOML: {exc}") from exc
    except RecursionError as exc:
        raise ValueError(f"{source}: nested too deeply to read") from exc
    return data


def load_config(path: str | Path) -> StudyConfig:
    """Read and validate a TOML study config (:func:`read_config`, then :func:`parse_config`).

    Raises:
        OSError: the file cannot be read.
        ValueError: bad TOML, an unknown key, an unknown learner or task, an empty grid or an
            option a learner or task rejects, each named with the file.
    """
    return parse_config(read_config(path), source=str(path))


def parse_config(data: Mapping[str, Any], source: str = "config") -> StudyConfig:
    """Validate a config given as a dict (the TOML layout of the module docstring)."""
    where = f"{source}:"
    if not isinstance(data, Mapping):
        raise ValueError(f"{where} a study config must be a table (a dict), got {short(data)}")
    _known(data, TOP_KEYS, where)
    name = data.get("name")
    if not isinstance(name, str) or not name or "/" in name or name.startswith("."):
        raise ValueError(f"{where} name must be a plain non-empty string, got {name!r}")
    description = data.get("description", "")
    if not isinstance(description, str):
        raise ValueError(f"{where} description must be a string, got {description!r}")
    if "root_seed" not in data:
        raise ValueError(
            f"{where} root_seed is missing: every session's randomness comes from it; "
            "add e.g. root_seed = 0"
        )
    root_seed = _integer(data.get("root_seed"), "root_seed", where)
    seeds = _seeds(data.get("seeds"), where)
    trials = _integer(data.get("trials", 60), "trials", where, minimum=1, maximum=MAX_TRIALS)
    stop_within = data.get("stop_within")
    if stop_within is not None and not (_number(stop_within) and stop_within > 0):
        raise ValueError(f"{where} stop_within must be a positive number, got {stop_within!r}")
    chunk_size = _integer(data.get("chunk_size", 64), "chunk_size", where, minimum=1)
    learners = [
        _entry(e, LEARNER_KEYS, "name", f"{where} [[learners]] #{i + 1}")
        for i, e in enumerate(_tables(data, "learners", where))
    ]
    tasks = [
        _entry(e, TASK_KEYS, "preset", f"{where} [[tasks]] #{i + 1}")
        for i, e in enumerate(_tables(data, "tasks", where))
    ]
    _check_size(learners, tasks, len(seeds), where)
    normalised = {
        "name": name,
        "description": description,
        "root_seed": root_seed,
        "seeds": seeds,
        "trials": trials,
        "stop_within": stop_within,
        "learners": learners,
        "tasks": tasks,
    }
    digest = hashlib.sha256(json.dumps(normalised, sort_keys=True).encode()).hexdigest()
    specs = _grid(learners, tasks, seeds, root_seed, where)
    return StudyConfig(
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
    for spec in tasks:
        preset = task_preset(spec["preset"])
        for label, options in _combinations(spec):
            try:
                task = preset.make(session_seeds(root_seed, label, 0).task, **options)
            except (TypeError, ValueError) as exc:
                raise ValueError(f"{where} task {label!r}: {exc}") from exc
            theta0 = getattr(task, "theta0", None)
            if theta0 is None:
                raise ValueError(f"{where} task {label!r} has no theta0 to start the learners from")
            task_cells.append((label, preset, options, theta0))
    learner_cells = []
    for spec in learners:
        entry = learner_entry(spec["name"])
        for label, options in _combinations(spec):
            if entry.available:  # a missing optional package is reported when the study runs
                for _, _, _, theta0 in task_cells:
                    try:
                        _close(entry.build(theta0, seed=0, **options))
                    except (TypeError, ValueError) as exc:
                        raise ValueError(f"{where} learner {label!r}: {exc}") from exc
            learner_cells.append((label, entry, options))
    labels = [(lc[0], tc[0]) for lc in learner_cells for tc in task_cells]
    if len(set(labels)) != len(labels):
        raise ValueError(f"{where} two grid cells share a label; give the entries distinct labels")
    specs: list[SessionSpec] = []
    for (l_label, entry, l_opts), (t_label, preset, t_opts, _), seed in itertools.product(
        learner_cells, task_cells, seeds
    ):
        specs.append(
            SessionSpec(
                len(specs),
                l_label,
                entry.name,
                l_opts,
                t_label,
                preset.name,
                t_opts,
                seed,
                entry,
                preset,
            )
        )
    return tuple(specs)


def _check_size(
    learners: list[dict[str, Any]], tasks: list[dict[str, Any]], seeds: int, where: str
) -> None:
    """Refuse a grid too large to plan before expanding it (counts only)."""

    def points(entry: dict[str, Any]) -> int:
        return math.prod(len(values) for values in entry["grid"].values())

    cells = sum(map(points, learners)) * sum(map(points, tasks))
    if cells > MAX_CELLS:
        raise ValueError(
            f"{where} the grid has {cells:,} learner × task cells, more than {MAX_CELLS:,}; "
            "split the study or shorten its grid lists"
        )
    if cells * seeds > MAX_SESSIONS:
        raise ValueError(
            f"{where} the grid has {cells * seeds:,} sessions ({cells:,} cells × {seeds:,} "
            f"seeds), more than {MAX_SESSIONS:,}; split the study into several stores"
        )


def _close(learner: Any) -> None:
    close = getattr(learner, "close", None)
    if callable(close):
        close()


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
        raise ValueError(f"{where} must be a table, got {short(entry)}")
    _known(entry, allowed, where)
    name = entry.get(key)
    known = learner_names() if key == "name" else task_names()
    what = "learner" if key == "name" else "task"
    if not isinstance(name, str) or name not in known:
        raise ValueError(f"{where}: unknown {what} {name!r}; known: {', '.join(known)}")
    options = entry.get("options", {})
    grid = entry.get("grid", {})
    for part, value in (("options", options), ("grid", grid)):
        if not isinstance(value, Mapping):
            raise ValueError(f"{where} {part} must be a table, got {short(value)}")
    for option, values in grid.items():
        if not isinstance(values, list) or not values:
            raise ValueError(f"{where} grid.{option} must be a non-empty list, got {short(values)}")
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
        if value > MAX_SESSIONS:
            raise ValueError(f"{where} seeds must be at most {MAX_SESSIONS:,}, got {value:,}")
        return list(range(value))
    if isinstance(value, list) and len(value) > MAX_SESSIONS:
        raise ValueError(f"{where} seeds lists {len(value):,} indices, more than {MAX_SESSIONS:,}")
    if isinstance(value, list) and value:
        seeds = [_integer(v, "seeds[]", where) for v in value]
        if len(set(seeds)) != len(seeds):
            raise ValueError(f"{where} seeds lists an index twice: {value}")
        return seeds
    raise ValueError(
        f"{where} seeds must be a count ≥ 1 or a non-empty list of indices, got {short(value)}"
    )


def _integer(
    value: Any, name: str, where: str, minimum: int = 0, maximum: int | None = None
) -> int:
    if isinstance(value, bool) or not isinstance(value, int) or value < minimum:
        raise ValueError(f"{where} {name} must be an integer ≥ {minimum}, got {short(value)}")
    if maximum is not None and value > maximum:
        raise ValueError(f"{where} {name} must be at most {maximum:,}, got {value:,}")
    return value


def _number(value: Any) -> bool:
    return isinstance(value, int | float) and not isinstance(value, bool) and np.isfinite(value)


def _known(data: Mapping[str, Any], allowed: set[str], where: str) -> None:
    unknown = sorted(set(data) - allowed)
    if unknown:
        raise ValueError(
            f"{where} unknown key {unknown[0]!r}; expected one of {', '.join(sorted(allowed))}"
        )
