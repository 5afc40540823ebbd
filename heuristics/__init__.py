"""Evolutionary stages of wpcn-opt: ``heuristics.upaop`` (hover points and powers) and ``heuristics.uttop``
(waypoints), each algorithm in its own small module, all on the core's vectorized evaluator."""

from . import upaop, uttop
from .upaop import place

__all__ = ["upaop", "uttop", "place"]
