"""What the UAV flies: a plan seen as sorties, each from home back to home (docs/formats.md, "Sorties").

A sortie climbs vertically from ``home_m`` (on the ground) to ``path_m[0]``, flies the straight pieces of
``path_m`` (hover points and waypoints in flight order), and descends vertically from ``path_m[-1]`` to home.
At each :class:`HoverStop` the UAV holds at ``path_m[path_index]`` for ``hold_s``.

This is the one view every consumer of a flown mission reads (export, report, viewer, energy checks); the
plan decides what its sorties are.  A plan without a home (the paper's closed tour) is one sortie that takes
off from and lands on the ground below its first hover point, so its climb and descent are vertical and the
tour itself is the paper's.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ._physics import hover_power_w, propulsion_power_w

__all__ = ["HoverStop", "Sortie", "closed_tour_sortie"]


@dataclass(frozen=True)
class HoverStop:
    """One hold at a hover point."""

    hover_index: int              #: row of ``plan.hover_points``
    path_index: int               #: vertex of ``Sortie.path_m`` where the UAV holds
    hold_s: float                 #: Th_j, max(charging, upload) time (Eq. 14)
    charging_s: float             #: Tc_j (Eq. 13a)
    upload_s: float               #: Tdc_j (Eq. 13b)
    charging_power_w: float       #: the UAV's charging power at this hover point
    devices: tuple[int, ...]      #: indices of the devices served here


@dataclass(frozen=True, eq=False)
class Sortie:
    """One flight from home to home (module docstring)."""

    home_m: np.ndarray            #: (3,) take-off and landing point on the ground, local frame, m
    path_m: np.ndarray            #: (P, 3) vertices flown between the climb and the descent, m
    stops: tuple[HoverStop, ...]  #: the holds, in flight order
    speed_mps: float              #: cruise speed of the flight legs

    @property
    def climb_m(self) -> float:
        """Vertical take-off climb from home to the first vertex."""
        return float(self.path_m[0, 2] - self.home_m[2])

    @property
    def descent_m(self) -> float:
        """Vertical landing descent from the last vertex to home."""
        return float(self.path_m[-1, 2] - self.home_m[2])

    @property
    def flight_length_m(self) -> float:
        """Flown length: the climb, every straight piece of ``path_m`` and the descent."""
        pieces = np.sqrt((np.diff(self.path_m, axis=0) ** 2).sum(-1)).sum()
        return float(abs(self.climb_m) + pieces + abs(self.descent_m))

    @property
    def hover_time_s(self) -> float:
        return float(sum(s.hold_s for s in self.stops))

    @property
    def flight_time_s(self) -> float:
        return self.flight_length_m / self.speed_mps

    @property
    def mission_time_s(self) -> float:
        """Flight plus hover time."""
        return self.flight_time_s + self.hover_time_s

    def energy_j(self, uav) -> dict:
        """Flight energy P(V) L / V and hover energy P(0) T_hover (Eq. 9 and 11) at this sortie's speed; the
        potential term vanishes from home to home."""
        flight = float(propulsion_power_w(self.speed_mps, uav)) * self.flight_length_m / self.speed_mps
        hover = hover_power_w(uav) * self.hover_time_s
        return {"flight_j": flight, "hover_j": hover, "total_j": flight + hover}


def closed_tour_sortie(plan) -> Sortie:
    """The paper's closed tour as one sortie: home is the ground below the first hover point."""
    sc = plan.scenario
    ev = plan.evaluation
    k = plan.n_waypoints
    served = plan.served_by()
    m = sc.n_hover_points
    nodes = np.concatenate([plan.hover_points[:, None, :], plan.waypoints], axis=1).reshape(-1, 3)
    path = np.concatenate([nodes, plan.hover_points[:1]], axis=0)
    q0 = plan.hover_points[0]
    home = np.array([q0[0], q0[1], float(sc.terrain.height(q0[:1], q0[1:2])[0])])
    stops = tuple(HoverStop(hover_index=j, path_index=j * (k + 1), hold_s=float(ev.hover_time_s[0, j]),
                            charging_s=float(ev.charging_time_s[0, j]), upload_s=float(ev.data_time_s[0, j]),
                            charging_power_w=float(plan.charging_power_w[j]),
                            devices=tuple(int(i) for i in np.flatnonzero(served == j)))
                  for j in range(m))
    return Sortie(home_m=home, path_m=path, stops=stops, speed_mps=float(sc.uav.speed_mps))
