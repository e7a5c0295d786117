"""The return to cruise checked when it begins (systems/level_decision; docs/traffic.md, "The
levels' own plans")."""

from __future__ import annotations

import numpy as np
import pytest

from drake_ca.core.config import VerticalEncounterConfig
from drake_ca.core.vertical.escape import evaluate
from drake_ca.systems.level_decision import RETURN_WAIT_S, LevelDecider
from drake_ca.systems.level_escape import View, line_coefficients

ALT, V = 10.0, 16.67
CFG = VerticalEncounterConfig()


def _plan():
    """Own plan on the line x = V t at y = 0: held at 18 m to t = 1 s, then the rest-to-rest septic
    down to cruise over [1, 3.7] s, the plan's last segment (power-basis coefficients in normalised
    time; after it the line at cruise)."""
    breaks = np.array([-1.0, 1.0, 3.7])
    c = line_coefficients(breaks, np.zeros(2), np.array([V, 0.0]), 0.0)
    c[:, 0, 2] = [18.0, 18.0]
    c[1, 4:8, 2] = -8.0 * np.array([35.0, -84.0, 70.0, -20.0])
    return breaks, c


def _view(peer_z):
    # at t = 1 s: own at x = V, z = 18, level; a peer head-on at z = peer_z, level, meeting the
    # own line at t = 2.5 s (where the return is halfway: z = 14)
    own, peer = [V, 0.0, 18.0], [V + 2 * V * 1.5, 0.0, peer_z]
    return View(np.array([own, peer]), np.array([[V, 0.0, 0.0], [-V, 0.0, 0.0]]), (None, 0))


def test_the_plan_holds_and_returns_at_cruise_as_planned():
    breaks, c = _plan()
    z = evaluate(breaks, c, [0.0, 1.0, 2.35, 3.7, 4.0], 0)[:, 2]
    assert z == pytest.approx([18.0, 18.0, 14.0, ALT, ALT], abs=1e-9)
    assert LevelDecider(CFG, ALT).return_start(breaks, c) == 1.0
    assert LevelDecider(CFG, ALT).return_start(breaks[:2], c[:1]) is None  # the hold alone: no return


def test_a_return_into_a_peer_waits_and_one_clear_of_it_goes():
    decider, (breaks, c) = LevelDecider(CFG, ALT), _plan()
    kw = dict(breaks_s=breaks, coefficients=c, p_line=np.array([V, 0.0]), v_line=np.array([V, 0.0]),
              climb_band_m=20.0)
    # a peer levelled at 14 m meets the return halfway down: the hold goes on RETURN_WAIT_S longer
    waited = decider.wait_to_return(1.0, _view(14.0), **kw)
    assert waited is not None
    b, w = waited
    assert b == pytest.approx(np.r_[breaks[:1], breaks[1:] + RETURN_WAIT_S], abs=0.0)
    assert np.array_equal(w[:, :, 2], c[:, :, 2])  # the same hold and return, later
    t = np.array([1.0, 1.0 + RETURN_WAIT_S, 2.35 + RETURN_WAIT_S, 4.0])
    assert evaluate(b, w, t, 0)[:, 2] == pytest.approx([18.0, 18.0, 14.0, ALT], abs=1e-9)
    assert evaluate(b, w, t, 0)[:, 0] == pytest.approx(V * t, abs=1e-9)  # still on the line
    # one 6 m below the cruise altitude (the return ends 6 m above it): it goes as planned
    assert decider.wait_to_return(1.0, _view(4.0), **kw) is None
