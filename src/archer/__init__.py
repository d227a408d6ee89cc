"""archer: learning to aim from multidimensional feedback.

ARCHER (vector regression on the feedback) and PoWER (EM policy search on a scalar return),
after Kormushev & Caldwell, with the paper's simulated archery task.
"""

from archer.experiments.journal import Session
from archer.experiments.optimize import OptimizeResult, optimize
from archer.experiments.session import SessionResult, run_session
from archer.learners import ARCHER, ARCHERConfig, Learner, PoWER, PoWERConfig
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
    "Session",
    "SessionResult",
    "__version__",
    "optimize",
    "run_session",
]
