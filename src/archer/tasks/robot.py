"""The ``robot`` scenario: the archery task as the iCub met it, not as the simulator did.

The paper's robot needed about 10 trials where the simulation needed 5, "due to bow
variability, measurement uncertainty and control errors" [CE §4.2]. This preset adds exactly
those three to the hand-vector parameterisation (θ = the bow hand relative to the string hand,
launch velocity k·θ), with the noise wrappers of :mod:`archer.tasks.noise`
(:func:`~archer.tasks.noise.with_noise`), in the order they act on a shot:

1. the learner commands θ, the bow hand relative to the string hand, metres;
2. **control error** (:class:`ControlNoise`): the arms reach θ + δ, δ ~ N(0, σ_hand² I);
3. **bow variability** (:class:`BowVariability`): the arrow leaves at g·k·(θ + δ), with a
   per-shot gain g = exp(σ_bow ε) (release by one finger, bow–arrow friction);
4. the arrow flies (drag-free, as in [CE §4.1]) to the face 2.2 m away [CE Fig. 4];
5. **measurement noise** (:class:`ObservationNoise`): the camera reports the hit with error
   σ_obs per component.

Every magnitude is [ours]: the papers give none. The defaults and why they are plausible:

* ``hand_gain`` k = 20 /s: the paper's launch speeds (about 4.6 m/s for a 2.2 m shot with a
  0.4–0.6 m apex, read off [CE Fig. 2]) then need a hand separation of about 0.23 m, which the
  iCub's arms (about 0.15 m upper arm + 0.14 m forearm each) can make.
* ``hand_std`` σ_hand = 2 mm per component of the relative hand position: the iCub is
  position-controlled through inverse kinematics solved as a constrained optimisation
  [RAS13 §7.6]; a few millimetres of residual error per hand, about 1.4 mm each summed in
  quadrature, is the usual order for such a child-size arm. Through k and the 0.5 s flight it
  moves the hit by about 2 cm.
* ``bow_std`` σ_bow = 1 % shot-to-shot in arrow speed: a toy bow released by a single finger
  joint [CE §4.2]; a 1 % speed change moves the hit by about g·t*² ≈ 2.4 cm vertically.
* ``observation_std`` σ_obs = 5 mm per component: the hit is found by colour segmentation of
  the arrow tip in a camera image [RAS13 §7.4] of a 0.5 m face; "the observation errors were
  kept very small" [CE §3.2], so a few pixels, a few millimetres.
"""

from __future__ import annotations

from dataclasses import dataclass

from archer._validation import SeedLike, positive
from archer.tasks.archery import ArcheryTask
from archer.tasks.base import Task
from archer.tasks.noise import with_noise


@dataclass(frozen=True)
class RobotPreset:
    """Magnitudes of the ``robot`` scenario; see the module docstring for their justification.

    Attributes:
        hand_gain: k, launch velocity per metre of hand vector, 1/s ([ours]: 20).
        hand_std: σ_hand, control error per component of the hand vector, m ([ours]: 0.002).
        bow_std: σ_bow, relative shot-to-shot spread of the arrow speed ([ours]: 0.01).
        observation_std: σ_obs, camera error per component of the hit, m ([ours]: 0.005).
    """

    hand_gain: float = 20.0
    hand_std: float = 0.002
    bow_std: float = 0.01
    observation_std: float = 0.005

    def __post_init__(self) -> None:
        positive(self.hand_gain, "hand_gain")
        positive(self.hand_std, "hand_std", allow_zero=True)
        positive(self.bow_std, "bow_std", allow_zero=True)
        positive(self.observation_std, "observation_std", allow_zero=True)

    def task(self, seed: SeedLike = None, *, hand_vector: bool = True) -> Task:
        """The noisy task; its three noises draw from three streams of ``seed``
        (:func:`~archer.tasks.noise.with_noise`).

        ``task.noiseless(theta)`` is the hit the commanded θ would give without any noise.
        With ``hand_vector=False`` θ is the launch velocity (m/s) instead, and the control
        error becomes k·σ_hand m/s: the same noises in the paper's simulation units.
        """
        archery = ArcheryTask(hand_gain=self.hand_gain if hand_vector else None)
        control_std = self.hand_std if hand_vector else self.hand_gain * self.hand_std
        return with_noise(
            archery,
            seed,
            observation_std=self.observation_std,
            control_std=control_std,
            gain_std=self.bow_std,
        )

    def learner_options(self) -> dict[str, dict[str, float]]:
        """The learners' θ-space scales converted to hand-vector metres (÷ k).

        The defaults are in m/s for the velocity θ: ARCHER's warm-up noise 0.5 m/s and
        tie-break radius 1 (m/s per metre of miss), PoWER's exploration 0.15 m/s.
        Pass them on: ``ARCHER(task.theta0, **preset.learner_options()["archer"])``.
        """
        k = self.hand_gain
        return {
            "archer": {"warmup_std": 0.5 / k, "tie_break_scale": 1.0 / k},
            "power": {"exploration_std": 0.15 / k},
        }
