"""What is aimed: θ in, a feedback vector out. Tasks never import learners.

Every named task is in :mod:`archer.tasks.presets`, the one table that commands, studies, sweeps
and the Gymnasium environments build tasks from.
"""

from archer.tasks.archery import ArcheryTask, ballistic_hit
from archer.tasks.base import FunctionTask, Outcome, Task, as_task
from archer.tasks.drag import DragArcheryTask, drag_hit
from archer.tasks.geometry import ArcheryGeometry
from archer.tasks.noise import (
    BowVariability,
    ControlNoise,
    NoiseWrapper,
    ObservationNoise,
    core_task,
    evaluate_each,
    noiseless_outcome,
    with_noise,
)
from archer.tasks.presets import make_task, register_task, task_names, task_preset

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
    "core_task",
    "drag_hit",
    "evaluate_each",
    "make_task",
    "noiseless_outcome",
    "register_task",
    "task_names",
    "task_preset",
    "with_noise",
]
