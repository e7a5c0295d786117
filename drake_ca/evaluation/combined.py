"""The combined maneuver (``sc+dc``) against the paper's SC/DC, by the offline optimum.

At every angle, the best fixed maneuver of each family on one (dV, phi) grid, under one
flyability veto (by default the exact rotor-thrust predicate of the flatness controller,
:class:`drake_ca.core.lateral.flyability.FlatFlyability`, which also covers the combined
maneuver): pure SC is the phi = 0 row, pure DC the dV = 0 column, and ``sc+dc`` the whole
grid, with the heading change signed (left or right). The decision rule of issue 11 is:
train the committed model with ``sc+dc`` when it lowers the optimum by more than 5 % at some
angle.
"""

from __future__ import annotations

import time
from dataclasses import replace

import numpy as np

from drake_ca.core.config import TRAINING_ANGLES_DEG, EncounterConfig
from drake_ca.core.detection import SearchConfig, detection_ranges
from drake_ca.core.encounter import check_angle
from drake_ca.core.errors import check_range
from drake_ca.core.lateral.flyability import FlatFlyability
from drake_ca.core.policy import CombinedManeuverBatch
from drake_ca.evaluation.offline import MAX_PAIRS_PER_CALL


def combined_optimum(angles_deg=TRAINING_ANGLES_DEG, *, speed_points: int = 21, heading_points: int = 41,
                     config: EncounterConfig | None = None, search: SearchConfig | None = None,
                     flyability=None) -> dict:
    """Best r* per angle for SC alone, DC alone and the combined maneuver (module docstring).

    Returns:
        ``{"angles_deg", "sc", "dc", "sc+dc"}``: per family, ``r_star_m``, ``speed_change_m_s``
        and ``heading_change_deg`` arrays over the angles, plus ``gain`` (1 - combined / best
        single) and the wall time.
    """
    check_range("speed_points", speed_points, 2, 1000)
    check_range("heading_points", heading_points, 3, 2001)
    angles = np.atleast_1d(check_angle(angles_deg)).astype(float)
    config = replace(EncounterConfig() if config is None else config, maneuver_family="sc+dc")
    fly = FlatFlyability(config) if flyability is None else flyability
    dv = np.linspace(0.0, config.max_speed_change_m_s, int(speed_points))
    phi = np.linspace(-config.max_heading_change_deg, config.max_heading_change_deg, int(heading_points))
    grid_dv, grid_phi = (x.ravel() for x in np.meshgrid(dv, phi, indexing="ij"))
    t0 = time.perf_counter()
    r = np.empty((grid_dv.size, angles.size))
    step = max(1, MAX_PAIRS_PER_CALL // angles.size)
    for j in range(0, grid_dv.size, step):
        sl = slice(j, j + step)
        r[sl] = detection_ranges(CombinedManeuverBatch(grid_dv[sl], grid_phi[sl]), angles, config=config,
                                 search=search, flyability=fly).r_star_m
    families = {"sc": grid_phi == 0.0, "dc": (grid_dv == 0.0) & (grid_phi != 0.0),
                "sc+dc": np.ones(grid_dv.size, dtype=bool)}
    out = {"angles_deg": angles}
    for name, sel in families.items():
        rr = np.where(sel[:, None], r, np.inf)
        k = np.argmin(rr, axis=0)
        out[name] = {"r_star_m": rr[k, np.arange(angles.size)], "speed_change_m_s": grid_dv[k],
                     "heading_change_deg": grid_phi[k]}
    single = np.minimum(out["sc"]["r_star_m"], out["dc"]["r_star_m"])
    out["gain"] = 1.0 - out["sc+dc"]["r_star_m"] / single
    out["wall_time_s"] = time.perf_counter() - t0
    out["grid"] = {"speed_points": int(speed_points), "heading_points": int(heading_points)}
    return out


__all__ = ["combined_optimum"]
