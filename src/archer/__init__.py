"""archer: learning to aim from multidimensional feedback.

ARCHER (vector regression on the feedback) and PoWER (EM policy search on a scalar return),
after Kormushev & Caldwell, with the paper's simulated archery task, the best peers (CMA-ES,
DFO-LS), an in-the-loop session journal, camera feedback and a parallel study engine.

References cited in the docstrings:

- [CE] P. Kormushev and D. G. Caldwell, "Comparative Evaluation of Reinforcement Learning with
  Scalar Rewards and Linear Regression with Multidimensional Feedback", Istituto Italiano di
  Tecnologia; §, Eq. and Fig. numbers refer to it.
- [RAS13] P. Kormushev, S. Calinon and D. G. Caldwell, "Reinforcement Learning in Robotics:
  Applications and Real-World Challenges", Robotics 2(3):122–148, 2013, doi:10.3390/robotics2030122.
- [ours]: a choice of this package where the papers give no value.

The full list is in ``docs/references.md``.
"""

from archer.learners import ARCHER, ARCHERConfig, Learner, PoWER, PoWERConfig, RobustARCHER
from archer.results.journal import Session
from archer.results.store import open_results
from archer.runs.optimize import OptimizeResult, optimize
from archer.runs.session import SessionResult, run_session
from archer.runs.sweep import sweep
from archer.tasks import ArcheryTask, Outcome

__version__ = "0.1.0"

__all__ = [
    "ARCHER",
    "ARCHERConfig",
    "ArcheryTask",
    "Learner",
    "OptimizeResult",
    "Outcome",
    "PoWER",
    "PoWERConfig",
    "RobustARCHER",
    "Session",
    "SessionResult",
    "__version__",
    "open_results",
    "optimize",
    "run_session",
    "sweep",
]
