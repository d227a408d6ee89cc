"""Shared fixtures of the vision tests: they need the ``vision`` extra."""

import numpy as np
import pytest

pytest.importorskip("cv2")
pytest.importorskip("sklearn")


@pytest.fixture(scope="session")
def seeded_set():
    """24 renders of the benchmark's distribution (random pose, lighting, noise, hit)."""
    from archer.vision.scenes import random_rendering

    return [random_rendering(np.random.SeedSequence(5, spawn_key=(i,))) for i in range(24)]
