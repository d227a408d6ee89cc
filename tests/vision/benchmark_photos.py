"""Photos of the renderer's named sets as ``benchmarks/bench_vision.py`` draws them, and the
detection the tests make of one: told only the face's diameter, given the previous photo."""

import zlib

import numpy as np

from archer.vision import DetectorConfig, detect
from archer.vision.scenes import SETS, make_sample


def photo(name, i):
    """Photo ``i`` of set ``name`` (from ``SeedSequence(2026, spawn_key=(crc32(name), i))``)."""
    key = zlib.crc32(name.encode())
    return make_sample(SETS[name], np.random.SeedSequence(2026, spawn_key=(key, i)))


def detect_photo(shot):
    """The detection of ``shot``, told only the face's diameter, with its previous photo."""
    config = DetectorConfig(face_diameter=shot.face_diameter)
    return detect(shot.image, config=config, previous=shot.previous)
