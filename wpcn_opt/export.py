"""Mission export: QGroundControl ``.plan``, MAVLink ``QGC WPL 110`` and GeoJSON.

The plan's local frame is east/north/up metres with the origin at a geodetic point ``(lat, lon, alt)``; local
(x, y, z) are converted to latitude/longitude with pyproj through the exact topocentric (ENU) -> geocentric ->
geodetic pipeline on WGS84.  Altitudes are written relative to home (the origin), MAV_FRAME_GLOBAL_RELATIVE_ALT
(frame 3), which is what the plan's z means: height above the devices' ground level at the origin.

Only a plan that passes verification (``wpcn_opt.refine.verify`` at the scenario's clearance: every flown
piece, hover points included, above the terrain by the margin) and whose hover placement satisfies C1-C4 is
exported; any other is refused (``UnverifiedPlan``, a ``NoSafePlanError``, exit 3) unless ``force=True``,
which exports it with ``"verified": false`` and the reason in the QGC and GeoJSON files' ``wpcn_opt`` metadata.

A scenario that carries a ``georeference`` (a real site, docs/sites.md) needs no origin: its local frame is
its DEM's projected CRS shifted by the georeference's origin, pyproj converts (x, y) to WGS84 through that CRS,
and altitudes are written absolute (z, the height in the DEM's vertical datum; MAV_FRAME_GLOBAL, frame 0, and
QGroundControl's AltitudeMode 2), home being the ground at the origin.

The mission flies hover point 1, the waypoints of segment 1, hover point 2, ..., hover point M, the waypoints of
segment M, and back to hover point 1.  Hover points hold for their hover time Th_j (param1 of NAV_WAYPOINT,
rounded up to 0.1 s); waypoints do not hold.
"""

from __future__ import annotations

import math

import numpy as np

from .core._errors import NoSafePlanError, ValidationError, format_value
from .core._jsonio import dumps, write_text_atomic
from .core._optional import OptionalModule
from .core._plan import Plan
from .core._validation import check_choice, check_real

__all__ = ["EXPORT_FORMATS", "GeoOrigin", "GeoreferencedFrame", "parse_origin", "mission_frame", "mission_items",
           "to_qgc_plan", "to_wpl", "to_geojson", "export_plan", "export_check", "UnverifiedPlan"]

EXPORT_FORMATS = ("qgc", "wpl", "geojson")
MAV_CMD_NAV_WAYPOINT = 16
MAV_FRAME_GLOBAL = 0
MAV_FRAME_GLOBAL_RELATIVE_ALT = 3
#: QGroundControl's altitude modes of a plan item: relative to home, absolute (AMSL)
QGC_ALTITUDE_RELATIVE = 1
QGC_ALTITUDE_ABSOLUTE = 2
#: QGC vehicle type: MAV_TYPE_QUADROTOR; firmware: MAV_AUTOPILOT_GENERIC (QGC accepts both stacks)
QGC_VEHICLE_TYPE = 2
QGC_FIRMWARE_TYPE = 0

#: the geodetic conversion; without the [export] extra, using it raises MissingDependency naming the extra
pyproj = OptionalModule("pyproj", extra="export", purpose="Mission export")


class UnverifiedPlan(NoSafePlanError):
    """A plan that is not verified collision-free (or breaks C1-C4) is not exported without ``force``."""


def export_check(plan: Plan) -> dict:
    """``{"verified": bool, "reason": str | None, "min_clearance_m": float}``: the verdict export writes."""
    from .refine import verify

    v = verify(plan)
    report = plan.constraint_report()
    reasons = []
    if not v.ok:
        reasons.append(f"the route collides at margin {v.margin_m:g} m (least clearance {v.min_clearance_m:.3g} m, "
                       f"pieces {v.colliding_segments[:10]})")
    if not report["feasible_hover"]:
        reasons.append("the hover placement breaks C1-C4")
    return {"verified": not reasons, "reason": "; ".join(reasons) or None,
            "min_clearance_m": float(v.min_clearance_m)}


class GeoOrigin:
    """A geodetic origin (latitude and longitude in degrees, WGS84 ellipsoidal altitude in m); altitudes are
    written relative to it."""

    mav_frame = MAV_FRAME_GLOBAL_RELATIVE_ALT
    qgc_altitude_mode = QGC_ALTITUDE_RELATIVE

    def __init__(self, lat_deg: float, lon_deg: float, alt_m: float = 0.0):
        self.lat_deg = check_real(lat_deg, "lat", owner="origin", lo=-90.0, hi=90.0)
        self.lon_deg = check_real(lon_deg, "lon", owner="origin", lo=-180.0, hi=180.0)
        self.alt_m = check_real(alt_m, "alt", owner="origin", lo=-500.0, hi=9000.0)

    def to_geodetic(self, enu_m: np.ndarray) -> np.ndarray:
        """(n, 3) local east/north/up metres -> (n, 3) latitude deg, longitude deg, altitude above home m."""
        t = pyproj.Transformer.from_pipeline(
            "+proj=pipeline +step +inv +proj=topocentric +ellps=WGS84 "
            f"+lat_0={self.lat_deg!r} +lon_0={self.lon_deg!r} +h_0={self.alt_m!r} +step +inv +proj=cart +ellps=WGS84")
        e = np.asarray(enu_m, dtype=float).reshape(-1, 3)
        lon, lat, _ = t.transform(e[:, 0], e[:, 1], e[:, 2])
        return np.column_stack([lat, lon, e[:, 2]])

    def __repr__(self):
        return f"GeoOrigin({self.lat_deg}, {self.lon_deg}, {self.alt_m})"


class GeoreferencedFrame:
    """The local frame of a georeferenced scenario (``Scenario.georeference``): (x, y) through the DEM's CRS to
    WGS84, z written as is (absolute, the DEM's vertical datum); home is the ground at the frame's origin."""

    mav_frame = MAV_FRAME_GLOBAL
    qgc_altitude_mode = QGC_ALTITUDE_ABSOLUTE

    def __init__(self, scenario):
        from .core._georef import LocalFrame

        if scenario.georeference is None:
            raise ValidationError(f"The scenario {scenario.name!r} has no georeference; give --origin LAT,LON[,ALT].")
        self.frame = LocalFrame.from_georeference(scenario.georeference)
        lat, lon = self.frame.to_wgs84(0.0, 0.0)
        self.lat_deg, self.lon_deg = float(lat), float(lon)
        self.alt_m = float(scenario.terrain.height(0.0, 0.0))

    def to_geodetic(self, xyz_m: np.ndarray) -> np.ndarray:
        """(n, 3) local x, y, z metres -> (n, 3) latitude deg, longitude deg, absolute altitude m."""
        p = np.asarray(xyz_m, dtype=float).reshape(-1, 3)
        lat, lon = self.frame.to_wgs84(p[:, 0], p[:, 1])
        return np.column_stack([lat, lon, p[:, 2]])

    def __repr__(self):
        return f"GeoreferencedFrame({self.lat_deg}, {self.lon_deg}, {self.alt_m})"


def mission_frame(plan: Plan, origin_text: str | None = None):
    """The frame export writes ``plan`` in: ``--origin`` when given, else the scenario's georeference."""
    if origin_text is not None:
        return parse_origin(origin_text)
    return GeoreferencedFrame(plan.scenario)


def parse_origin(text: str) -> GeoOrigin:
    """``"LAT,LON[,ALT]"`` -> GeoOrigin, with a clear error naming the part that is wrong."""
    parts = [p.strip() for p in str(text).split(",")]
    if len(parts) not in (2, 3):
        raise ValidationError(f"The origin must be LAT,LON or LAT,LON,ALT in degrees and metres. Got "
                              f"{format_value(text)}.")
    try:
        values = [float(p) for p in parts]
    except ValueError:
        raise ValidationError(f"The origin must be numbers LAT,LON[,ALT]. Got {format_value(text)}.") from None
    return GeoOrigin(*values)


def mission_items(plan: Plan, origin: GeoOrigin) -> list[dict]:
    """The mission as a list of items ``{"lat", "lon", "alt", "hold_s", "kind", "index"}`` in flight order
    (``plan.sorties``): the closed tour closes back at the first hover point; a mission with a home flies each
    sortie from the take-off point above home (kind ``takeoff``, index -1) back to it."""
    items = []
    for sortie in plan.sorties:
        stops = {st.path_index: st for st in sortie.stops}
        last = len(sortie.path_m) - 1
        index = -1
        for i, (lat, lon, alt) in enumerate(origin.to_geodetic(sortie.path_m)):
            kind, hold = "waypoint", 0.0
            if i in stops:
                kind, index = "hover", stops[i].hover_index
                hold = math.ceil(float(stops[i].hold_s) * 10) / 10
            elif plan.scenario.has_home and i in (0, last):
                kind, index = "takeoff", -1
            elif i == last:                       # the closed tour back at its first hover point
                kind, index = "hover", sortie.stops[0].hover_index
            items.append({"lat": float(lat), "lon": float(lon), "alt": float(alt), "hold_s": hold, "kind": kind,
                          "index": int(index)})
    return items


def to_qgc_plan(plan: Plan, origin: GeoOrigin) -> dict:
    """A QGroundControl plan file (``fileType: Plan``, mission version 2) of NAV_WAYPOINT simple items."""
    items = []
    for n, it in enumerate(mission_items(plan, origin), start=1):
        items.append({
            "AMSLAltAboveTerrain": None, "Altitude": it["alt"], "AltitudeMode": origin.qgc_altitude_mode,
            "autoContinue": True, "command": MAV_CMD_NAV_WAYPOINT, "doJumpId": n, "frame": origin.mav_frame,
            "params": [it["hold_s"], 0, 0, None, it["lat"], it["lon"], it["alt"]], "type": "SimpleItem",
        })
    speed = float(plan.scenario.uav.speed_mps)
    return {
        "fileType": "Plan", "version": 1, "groundStation": "QGroundControl",
        "mission": {"version": 2, "firmwareType": QGC_FIRMWARE_TYPE, "vehicleType": QGC_VEHICLE_TYPE,
                    "cruiseSpeed": speed, "hoverSpeed": speed, "items": items,
                    "plannedHomePosition": [origin.lat_deg, origin.lon_deg, origin.alt_m]},
        "geoFence": {"circles": [], "polygons": [], "version": 2},
        "rallyPoints": {"points": [], "version": 2},
    }


def to_wpl(plan: Plan, origin: GeoOrigin) -> str:
    """A MAVLink ``QGC WPL 110`` waypoint file: line 0 is home (absolute altitude), then the mission."""
    rows = ["QGC WPL 110",
            "\t".join(["0", "1", str(MAV_FRAME_GLOBAL), str(MAV_CMD_NAV_WAYPOINT), "0", "0", "0", "0",
                       f"{origin.lat_deg:.8f}", f"{origin.lon_deg:.8f}", f"{origin.alt_m:.3f}", "1"])]
    for n, it in enumerate(mission_items(plan, origin), start=1):
        rows.append("\t".join([str(n), "0", str(origin.mav_frame), str(MAV_CMD_NAV_WAYPOINT),
                               f"{it['hold_s']:.1f}", "0", "0", "0", f"{it['lat']:.8f}", f"{it['lon']:.8f}",
                               f"{it['alt']:.3f}", "1"]))
    return "\n".join(rows) + "\n"


def to_geojson(plan: Plan, origin: GeoOrigin) -> dict:
    """GeoJSON FeatureCollection: the route as a LineString (lon, lat, alt) and each hover point as a Point
    with its hover time, powers and covered count."""
    items = mission_items(plan, origin)
    ev = plan.evaluation
    features = [{"type": "Feature", "geometry": {"type": "LineString",
                                                 "coordinates": [[i["lon"], i["lat"], i["alt"]] for i in items]},
                 "properties": {"kind": "route", "length_m": plan.objectives.f3}}]
    geo = origin.to_geodetic(plan.hover_points)
    for j, (lat, lon, alt) in enumerate(geo):
        features.append({"type": "Feature", "geometry": {"type": "Point", "coordinates": [lon, lat, alt]},
                         "properties": {"kind": "hover", "order": j + 1,
                                        "hover_time_s": float(ev.hover_time_s[0, j]),
                                        "charging_time_s": float(ev.charging_time_s[0, j]),
                                        "data_time_s": float(ev.data_time_s[0, j]),
                                        "charging_power_w": float(plan.charging_power_w[j]),
                                        "covered": int(ev.served_count[0, j])}})
    return {"type": "FeatureCollection", "features": features}


def export_plan(plan: Plan, fmt: str, origin: GeoOrigin, path, *, force: bool = False) -> dict:
    """Write ``plan`` as ``fmt`` (qgc, wpl, geojson) to ``path`` atomically, after ``export_check``: a plan that
    is not verified raises ``UnverifiedPlan`` (nothing written) unless ``force``.  Returns the check."""
    check_choice(fmt, "format", EXPORT_FORMATS)
    pyproj.require()  # a missing extra is said before any work
    check = export_check(plan)
    if not check["verified"] and not force:
        raise UnverifiedPlan(f"Not exported: {check['reason']}; refine the plan (wpcn-opt refine) or pass --force.")
    meta = {"generator": "wpcn-opt", "verified": check["verified"], "reason": check["reason"],
            "min_clearance_m": check["min_clearance_m"], "margin_m": plan.scenario.clearance_m}
    if fmt == "qgc":
        text = dumps({**to_qgc_plan(plan, origin), "wpcn_opt": meta}, indent=2) + "\n"
    elif fmt == "wpl":
        text = to_wpl(plan, origin)
    else:
        text = dumps({**to_geojson(plan, origin), "wpcn_opt": meta}, indent=1) + "\n"
    write_text_atomic(path, text)
    return check
