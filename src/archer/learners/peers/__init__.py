"""Adapters around the best peers, behind the same ask/tell contract: pycma and DFO-LS."""

from archer.learners.peers.cma_es import CMAES, CMAESConfig
from archer.learners.peers.dfols import DFOLS, DFOLSConfig

__all__ = ["CMAES", "DFOLS", "CMAESConfig", "DFOLSConfig"]
