"""Where tasks and learners meet: sessions, the seeding rule, study configs and the engine.

The only package that joins a task and a learner; tasks and learners know nothing of each other.
"""

from archer.runs.optimize import OptimizeResult, optimize
from archer.runs.session import SessionResult, run_session, run_sessions
from archer.runs.sweep import sweep

__all__ = ["OptimizeResult", "SessionResult", "optimize", "run_session", "run_sessions", "sweep"]
