"""What is aimed: θ in, a feedback vector out. Tasks never import learners."""

from archer.tasks.archery import ArcheryTask, ballistic_hit
from archer.tasks.base import FunctionTask, Outcome, Task, as_task

__all__ = ["ArcheryTask", "FunctionTask", "Outcome", "Task", "as_task", "ballistic_hit"]
