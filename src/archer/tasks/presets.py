"""The task presets: every named task archer ships, in one table.

Commands, studies, sweep configs, the Gymnasium ids and the benchmarks all build their tasks from
here, by name, with options on top of the preset's own::

    make_task("paper")                                   # the paper's task [CE §4.1]
    make_task("drag_wind", seed, observation_std=0.01)   # a preset plus observation noise
    register_task("mine", lambda seed, **options: MyTask(**options), description="...")

``seed`` is the session's task stream (a ``SeedSequence``); the noise wrappers draw from its
children (:func:`~archer.tasks.noise.with_noise`). Every archery preset takes the task's fields
(``distance``, ``start``, ``drag``, …) and the noise levels ``observation_std``, ``control_std``
and ``gain_std`` as options. Success is judged on the noise-free outcome of the commanded θ
(:func:`~archer.tasks.noise.noiseless_outcome`); learners see only the noisy feedback.

=================  =========================================================================
name               what it is
=================  =========================================================================
paper              the paper's task [CE §4.1]: ballistic, D = 2.2 m, no noise; θ₀ misses by
                   0.32 m
drag               quadratic drag and wind (:class:`~archer.tasks.drag.DragArcheryTask`)
obs_1cm            the paper's task with observation noise σ_r = 1 cm per component
obs_3cm_ctrl       observation noise 3 cm and control noise 0.05 m/s per component: one shot's
                   feedback is off by about 6 cm, more than the 5 cm success radius
drag_wind          drag k = 0.03 /m, a 1.5 m/s cross-wind, 10 RK4 steps per flight (0.1 µm
                   from a 200-step reference): the nonlinearity [CE §3.2] says calls for a
                   small N
target_10m         a target 10 m away, θ₀ = (8, 0.3, 6.5) m/s, missing by 0.59 m
far_start          the paper's task from θ₀ = (4, 1.5, 4) m/s, missing by 1.09 m
drag_wind_obs_1cm  drag and wind and 1 cm observation noise
bow_2pct           bow variability: every shot's speed scaled by exp(0.02 ε)
robot              the robot as the paper met it (:mod:`archer.tasks.robot`): θ = hand vector
                   in metres, control error, bow variability and camera error
robot_velocity     the same noises with θ = launch velocity (m/s)
moving_target      the paper's task aimed at a new point of the face every 20 trials
                   (:mod:`archer.tasks.changing`)
moved_face         the face at 2.2 m for 30 trials, then moved to 2–4 m
drift              drag, the bow's speed falling 5 % over 300 trials, a cross-wind turning
                   from −1.5 to +1.5 m/s, observation noise 1 cm
=================  =========================================================================
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any

from archer._validation import SeedLike, lookup, new_name
from archer.tasks.archery import ArcheryTask
from archer.tasks.base import Task
from archer.tasks.changing import drifting, moved_face, moving_target
from archer.tasks.drag import DragArcheryTask
from archer.tasks.noise import NOISE_OPTIONS, with_noise
from archer.tasks.robot import RobotPreset

TaskBuilder = Callable[..., Task]
"""``build(seed, **options) -> Task``; ``seed`` is the session's task stream."""


@dataclass(frozen=True)
class TaskPreset:
    """One named task.

    Attributes:
        name: the name commands and configs use.
        build: ``build(seed, **options) -> Task``.
        fixed: the preset's own options as ``(key, value)`` pairs; call-time options override.
        description: one line for tables.
    """

    name: str
    build: TaskBuilder
    fixed: tuple[tuple[str, Any], ...] = ()
    description: str = ""

    @property
    def options(self) -> dict[str, Any]:
        """The preset's own options as a dict."""
        return dict(self.fixed)

    def make(self, seed: SeedLike = None, **options: Any) -> Task:
        """The task, with the preset's options overridden by ``options``."""
        return self.build(seed, **{**self.options, **options})


def archery_builder(core: type[ArcheryTask] | type[DragArcheryTask]) -> TaskBuilder:
    """``build(seed, **options)`` for an archery task class: its fields, then the noise levels
    of :func:`~archer.tasks.noise.with_noise`."""

    def build(seed: SeedLike = None, **options: Any) -> Task:
        fields = {k: _tuple(v) for k, v in options.items() if k not in NOISE_OPTIONS}
        noise = {k: v for k, v in options.items() if k in NOISE_OPTIONS}
        return with_noise(core(**fields), seed, **noise)

    build.__doc__ = f"{core.__name__} with the noise levels of with_noise."
    return build


def robot_task(seed: SeedLike = None, *, hand_vector: bool = True, **magnitudes: Any) -> Task:
    """The ``robot`` preset: :meth:`RobotPreset.task` with the preset's magnitudes."""
    return RobotPreset(**magnitudes).task(seed, hand_vector=hand_vector)


def _tuple(value: Any) -> Any:
    """TOML and JSON give lists; the frozen task fields want tuples."""
    return tuple(value) if isinstance(value, list) else value


_PRESETS: dict[str, TaskPreset] = {}


def register_task(
    name: str,
    build: TaskBuilder,
    *,
    description: str = "",
    replace: bool = False,
    **options: Any,
) -> TaskPreset:
    """Register ``build(seed, **options) -> Task`` under ``name``, with ``options`` fixed."""
    new_name(name, _PRESETS, "task", replace)
    if not callable(build):
        raise TypeError(f"the builder of task {name!r} must be callable, got {build!r}")
    preset = TaskPreset(name, build, tuple(sorted(options.items())), description)
    _PRESETS[name] = preset
    return preset


def task_preset(name: str) -> TaskPreset:
    """The preset called ``name``; ``ValueError`` listing the registered names otherwise."""
    return lookup(_PRESETS, name, "task")


def task_names() -> list[str]:
    """Every registered task name, shipped ones first."""
    return list(_PRESETS)


def make_task(name: str, seed: SeedLike = None, **options: Any) -> Task:
    """Build the task called ``name`` with ``options`` on top of the preset's own."""
    return task_preset(name).make(seed, **options)


def presets() -> Mapping[str, TaskPreset]:
    """The table itself (read-only view)."""
    return dict(_PRESETS)


_ARCHERY = archery_builder(ArcheryTask)
_DRAG = archery_builder(DragArcheryTask)
_WIND = {"drag": 0.03, "wind": (0.0, 1.5, 0.0), "steps": 10}
for _name, _build, _description, _options in (
    ("paper", _ARCHERY, "the paper's task, no noise", {}),
    ("drag", _DRAG, "quadratic drag and wind", {}),
    ("obs_1cm", _ARCHERY, "observation noise 1 cm", {"observation_std": 0.01}),
    (
        "obs_3cm_ctrl",
        _ARCHERY,
        "observation noise 3 cm + control noise 0.05 m/s",
        {"observation_std": 0.03, "control_std": 0.05},
    ),
    ("drag_wind", _DRAG, "drag 0.03 /m + 1.5 m/s cross-wind", _WIND),
    ("target_10m", _ARCHERY, "target 10 m away", {"distance": 10.0, "start": (8.0, 0.3, 6.5)}),
    ("far_start", _ARCHERY, "start misses by 1.09 m", {"start": (4.0, 1.5, 4.0)}),
    (
        "drag_wind_obs_1cm",
        _DRAG,
        "drag + cross-wind + observation noise 1 cm",
        {**_WIND, "observation_std": 0.01},
    ),
    ("bow_2pct", _ARCHERY, "bow variability, 2 % speed spread", {"gain_std": 0.02}),
    ("robot", robot_task, "the robot: hand-vector θ, control, bow and camera noise", {}),
    (
        "robot_velocity",
        robot_task,
        "the robot's noises with θ = launch velocity",
        {"hand_vector": False},
    ),
):
    register_task(_name, _build, description=_description, **_options)


def general_builder(make: Callable[[], Task]) -> TaskBuilder:
    """``build(seed, **noise)`` for a general task (:mod:`archer.tasks.general`): the task,
    wrapped in the noise levels of :func:`~archer.tasks.noise.with_noise`."""

    def build(seed: SeedLike = None, **noise: Any) -> Task:
        return with_noise(make(), seed, **noise)

    return build


def _general() -> None:
    """The general tasks of the ``general`` study (docs/benchmark.md, "Beyond archery")."""
    from functools import partial

    from archer.tasks import general as g

    tasks: list[tuple[str, Callable[[], Task], str, dict[str, Any]]] = [
        ("arm3", partial(g.planar_arm, 3), "planar 3-link arm reaching a point, 5 mm", {}),
        ("arm5", partial(g.planar_arm, 5), "planar 5-link arm", {}),
        ("arm7", partial(g.planar_arm, 7), "planar 7-link arm", {}),
        ("arm_spatial", g.spatial_arm, "spatial arm: base yaw + 3 pitch joints, (x, y, z)", {}),
        ("bounce", g.bounce_throw, "a ball bounced once into a cup, 2 cm", {}),
        ("map6x3", partial(g.smooth_map, 6, 3), "smooth map R^6 -> R^3", {}),
        ("map4x4", partial(g.smooth_map, 4, 4), "smooth map R^4 -> R^4", {}),
        ("map3x6", partial(g.smooth_map, 3, 6), "smooth map R^3 -> R^6, residual > 0", {}),
        (
            "map4x4_scaled",
            partial(g.smooth_map, 4, 4, scales=(1e3, 1.0, 1e-3, 10.0)),
            "R^4 -> R^4 with theta scaled by 1e3, 1, 1e-3, 10",
            {},
        ),
        (
            "arm3_obs",
            partial(g.planar_arm, 3),
            "planar 3-link arm, 3 mm observation noise",
            {"observation_std": 0.003},
        ),
        (
            "arm5_ctrl",
            partial(g.planar_arm, 5),
            "planar 5-link arm, 0.01 rad execution noise",
            {"control_std": 0.01},
        ),
        (
            "map6x3_obs",
            partial(g.smooth_map, 6, 3),
            "R^6 -> R^3, observation noise 0.01",
            {"observation_std": 0.01},
        ),
    ]
    tasks += [
        (name, partial(g.mgh, name), "Moré–Garbow–Hillstrom", {})
        for name in (*g.PROBLEMS, *g.HELD_OUT)
    ]
    for name, make, description, options in tasks:
        register_task(name, general_builder(make), description=description, **options)


_general()
register_task(
    "moving_target", moving_target, description="a new target on the face every 20 trials"
)
register_task("moved_face", moved_face, description="the face moved from 2.2 m to 2–4 m")
register_task(
    "drift",
    drifting,
    description="bow speed −5 % and a cross-wind −1.5 → +1.5 m/s over 300 trials, 1 cm noise",
    speed=(1.0, 0.95),
    wind=(-1.5, 1.5),
    drag=0.03,
    observation_std=0.01,
)
