"""The closed loop through a camera: every feedback ARCHER gets is measured in a rendered photo.

The simulator is used only to know where the arrow truly lands, so that the renderer can draw
it there; the learner never sees the simulator's numbers. Each shot: ``θ = learner.ask()`` →
true hit (hidden) → photo (:func:`archer.vision.render.render`, random lighting and noise) →
:func:`archer.vision.detect.detect` → ``learner.tell(θ, detected hit)``.

The camera is the rig's, on a levelled mount, so its roll is declared to the detector
(``DetectorConfig(roll_deg=...)``).

When the photo gives no hit (the arrow off the face or the boss, no arrow found, several
candidates, or a detection below the confidence threshold) the shot still counts as a trial (it
cost an arrow), but no hit is made up: the learner is told the trial failed
(:meth:`~archer.learners.base.Learner.tell_failure`) and chooses its next shot itself. ARCHER,
having learned nothing new, would propose the same shot again; a failed θ counts as a repeat for
its tie-break, so it shoots around its best measured shot instead.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from archer._validation import Array, SeedLike, as_rng, at_least, positive
from archer.learners.base import Learner
from archer.results.export import atomic_write_bytes
from archer.tasks.archery import ArcheryTask
from archer.vision.colour import ColourModel
from archer.vision.detect import DetectorConfig, detect
from archer.vision.errors import VisionError
from archer.vision.render import Camera, Scene, render
from archer.vision.scenes import random_conditions

DEMO_SIZE = (1280, 960)


@dataclass(frozen=True, eq=False)  # array fields: compare by identity
class CameraTrial:
    """One shot of a camera session.

    Attributes:
        theta: the executed θ.
        true_hit: where the arrow truly landed (hidden from the learner); ``None`` if it never
            reached the target plane.
        detected: the detector's hit, or ``None`` when the photo gave none.
        confidence: the detection's confidence, or ``None``.
        failure: why the photo gave no hit (the detector's message), or ``None``.
    """

    theta: Array
    true_hit: Array | None
    detected: Array | None
    confidence: float | None
    failure: str | None

    @property
    def told(self) -> bool:
        """Whether the learner was told this shot."""
        return self.detected is not None


@dataclass(frozen=True)
class CameraSessionResult:
    """Every shot of one camera session, in order, and why it stopped (``budget``/``within``)."""

    trials: tuple[CameraTrial, ...]
    stop_reason: str

    @property
    def n_trials(self) -> int:
        """Shots fired."""
        return len(self.trials)

    @property
    def true_distances(self) -> Array:
        """True distance of each shot from the centre (inf where the arrow never arrived)."""
        return np.array(
            [np.inf if t.true_hit is None else float(np.hypot(*t.true_hit)) for t in self.trials]
        )

    @property
    def measurement_errors(self) -> Array:
        """‖detected − true‖ of each told shot, metres."""
        return np.array(
            [
                float(np.linalg.norm(t.detected - t.true_hit))
                for t in self.trials
                if t.detected is not None and t.true_hit is not None
            ]
        )

    def first_hit(self, radius: float = 0.05) -> int | None:
        """1-based shot of the first *true* hit within ``radius`` of the centre, or ``None``."""
        positive(radius, "radius")
        hits = np.flatnonzero(self.true_distances < radius)
        return int(hits[0]) + 1 if hits.size else None


def demo_camera(scene: Scene, size: tuple[int, int] = DEMO_SIZE) -> Camera:
    """The demo's camera: beside and above the archer, framing the whole boss [ours]."""
    position = np.array([0.3, -0.5, scene.target_height + 0.4])
    dist = float(np.linalg.norm(scene.centre - position))
    return Camera(
        position=(0.3, -0.5, scene.target_height + 0.4),
        look_at=tuple(scene.centre),
        focal_px=0.9 * size[1] * dist / (scene.boss_size + 0.1),
        width=size[0],
        height=size[1],
    )


def impact_direction(task: ArcheryTask, theta: Array) -> Array:
    """Flight direction of the arrow when it reaches the plane (drag-free ballistics)."""
    v = task.velocity(theta)
    t = task.distance / v[0]
    return np.array([v[0], v[1], v[2] - task.gravity * t])


def run_camera_session(
    task: ArcheryTask,
    learner: Learner,
    *,
    trials: int = 60,
    stop_within: float | None = None,
    scene: Scene | None = None,
    camera: Camera | None = None,
    model: ColourModel | None = None,
    seed: SeedLike = None,
    image_dir: str | Path | None = None,
) -> CameraSessionResult:
    """Run ``learner`` on ``task`` with every feedback measured in a rendered photo.

    Args:
        task: the archery task, used only to place the arrow in the picture.
        learner: an ask/tell learner with target (0, 0) (the face centre).
        trials: shots to fire, at least 1 (shots without a measurement count).
        stop_within: stop at the first *measured* hit closer than this to the centre.
        scene: the scene (default: the task's distance, height and face on a 1.5 m boss).
        camera: the camera (default :func:`demo_camera`, 1280×960).
        model: calibrated colour models (default: colours adapted to each photo).
        seed: seed of the lighting and the image noise.
        image_dir: if given, every photo is written there as ``shot_NNN.jpg``.

    Returns:
        The :class:`CameraSessionResult`.
    """
    at_least(trials, 1, "trials")
    if stop_within is not None:
        positive(stop_within, "stop_within")
    scene = scene or Scene(
        distance=task.distance, target_height=task.target_height, face_diameter=task.face_diameter
    )
    camera = camera or demo_camera(scene)
    config = DetectorConfig(
        face_diameter=scene.face_diameter,
        tip_diameter=scene.tip_diameter,
        max_radius=scene.boss_size / 2,
        roll_deg=camera.roll_deg,  # the rig's camera mount is levelled: its roll is declared
    )
    rng = as_rng(seed)
    out_dir = None if image_dir is None else Path(image_dir)
    if out_dir is not None:
        out_dir.mkdir(parents=True, exist_ok=True)
    shots: list[CameraTrial] = []
    stop_reason = "budget"
    for k in range(trials):
        theta = learner.ask()
        outcome = task.evaluate(theta)
        true_hit = np.asarray(outcome.feedback, float) if bool(outcome.reached) else None
        photo = render(
            true_hit,
            scene=scene,
            camera=camera,
            conditions=random_conditions(rng),
            arrow_directions=impact_direction(task, theta) if true_hit is not None else None,
            seed=rng,
            supersample=1,
        )
        if out_dir is not None:
            _save_photo(out_dir / f"shot_{k + 1:03d}.jpg", photo.image)
        detected, confidence, failure = None, None, None
        try:
            found = detect(photo.image, model, config)
            confidence = found.confidence
            if found.reliable:
                detected = found.hit
            else:
                failure = f"unreliable detection (confidence {found.confidence:.2f})"
        except VisionError as exc:
            failure = str(exc)
        shots.append(CameraTrial(theta, true_hit, detected, confidence, failure))
        if detected is None:
            learner.tell_failure(theta)
            continue
        learner.tell(theta, detected)
        if stop_within is not None and np.hypot(*detected) < stop_within:
            stop_reason = "within"
            break
    return CameraSessionResult(tuple(shots), stop_reason)


def _save_photo(path: Path, image: Any) -> None:
    """Write ``image`` as a JPEG through the atomic writer (a failed encoding is an error)."""
    import cv2

    ok, data = cv2.imencode(".jpg", image)
    if not ok:
        raise OSError(f"cannot encode {str(path)!r} as a JPEG")
    atomic_write_bytes(path, data.tobytes())
