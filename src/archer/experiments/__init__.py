"""Sessions, sweeps and storage: the only place that joins tasks and learners."""

from archer.experiments.session import SessionResult, run_session

__all__ = ["SessionResult", "run_session"]
