"""What is aimed: θ in, a feedback vector out. Tasks never import learners."""

from archer.tasks.archery import ArcheryTask, ballistic_hit
from archer.tasks.base import FunctionTask, Outcome, Task, as_task
from archer.tasks.drag import DragArcheryTask, drag_hit
from archer.tasks.geometry import ArcheryGeometry
from archer.tasks.noise import (
    BowVariability,
    ControlNoise,
    NoiseWrapper,
    ObservationNoise,
    evaluate_each,
    noiseless_outcome,
)

__all__ = [
    "ArcheryGeometry",
    "ArcheryTask",
    "BowVariability",
    "ControlNoise",
    "DragArcheryTask",
    "FunctionTask",
    "NoiseWrapper",
    "ObservationNoise",
    "Outcome",
    "Task",
    "as_task",
    "ballistic_hit",
    "drag_hit",
    "evaluate_each",
    "noiseless_outcome",
]
