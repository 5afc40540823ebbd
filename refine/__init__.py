"""Refinement of heuristic plans (DESIGN.md 7): CasADi/IPOPT waypoint NLP, cvxpy/Clarabel power program and
python-fcl collision verification.  Imports ``wpcn_opt`` only."""

__all__: list[str] = []
