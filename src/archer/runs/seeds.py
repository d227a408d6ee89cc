"""The one seeding rule of every study: (root seed, cell, session) → a learner and a task stream.

Session s of the task cell c of a study with root seed R draws

* its learner's randomness from ``SeedSequence(R, spawn_key=(crc32(c), s, 0))``;
* its task's randomness (noise) from ``SeedSequence(R, spawn_key=(crc32(c), s, 1))``.

The cell is the task's label in the study (a preset name, or the label with its grid values,
e.g. ``drag-wind[observation_std=0.01]``). Every learner of a cell gets the same two streams in
session s, so all learners meet the same noise and start from the same draws (common random
numbers: cells are compared on paired sessions). The streams depend on nothing else: not on the
worker count, the backend, the order of the sessions or the other cells of the study.
"""

from __future__ import annotations

import zlib
from typing import NamedTuple

import numpy as np


class SessionSeeds(NamedTuple):
    """The two streams of one session."""

    learner: np.random.SeedSequence
    task: np.random.SeedSequence


def cell_key(cell: str) -> int:
    """The cell's place in the spawn key: CRC-32 of its label (stable across runs and Pythons)."""
    return zlib.crc32(cell.encode("utf-8"))


def session_seeds(root_seed: int, cell: str, session: int) -> SessionSeeds:
    """The learner and task streams of session ``session`` of task cell ``cell``."""
    key = (cell_key(cell), session)
    return SessionSeeds(
        np.random.SeedSequence(root_seed, spawn_key=(*key, 0)),
        np.random.SeedSequence(root_seed, spawn_key=(*key, 1)),
    )
