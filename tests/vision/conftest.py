"""Shared fixtures of the vision tests: they need the ``vision`` extra."""

import numpy as np
import pytest

pytest.importorskip("cv2")
pytest.importorskip("sklearn")


class LazyRenders:
    """Renders i of a seeded set, made on first use and kept (a render takes most of a second,
    and a test that needs six should not wait for twenty-four)."""

    def __init__(self, count):
        self.count = count
        self.done = {}

    def __len__(self):
        return self.count

    def __getitem__(self, index):
        if isinstance(index, slice):
            return [self[i] for i in range(*index.indices(self.count))]
        if not 0 <= index < self.count:
            raise IndexError(index)
        if index not in self.done:
            from archer.vision.scenes import random_rendering

            self.done[index] = random_rendering(np.random.SeedSequence(5, spawn_key=(index,)))
        return self.done[index]

    def __iter__(self):
        return (self[i] for i in range(self.count))


@pytest.fixture(scope="session")
def seeded_set():
    """24 renders of the benchmark's distribution (random pose, lighting, noise, hit)."""
    return LazyRenders(24)
