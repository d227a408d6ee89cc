"""Where data lives: the results store, the in-the-loop session journal, and exports."""

from archer.results.journal import Session
from archer.results.store import ResultsStore, SessionRecord, StoreError, TrialRow, open_results

__all__ = ["ResultsStore", "Session", "SessionRecord", "StoreError", "TrialRow", "open_results"]
