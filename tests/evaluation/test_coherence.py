"""Vertical roles under noise: the measured disagreement rate of both role rules (issue 17)."""

import numpy as np
import pytest

from drake_ca.core.encounter import Encounter, standard_encounter
from drake_ca.core.maneuvers import decision_context
from drake_ca.core.vertical.plan import a_takes_reference_role
from drake_ca.evaluation.coherence import role_disagreement
from tests.legacy_vc import legacy_vc


@pytest.mark.parametrize("rule", ["reference", "course"])
def test_noise_free_roles_are_complementary(rule):
    out = role_disagreement(role_rule=rule, position_noise_std_m=0.0, velocity_noise_std_m_s=0.0, n=4000, seed=5)
    assert out["n"] > 2500 and out["disagreements"] == 0


@pytest.mark.parametrize("rule,sigma_p", [
    ("reference", 0.1),
    pytest.param("course", 0.1, marks=pytest.mark.slow),
    pytest.param("reference", 1.0, marks=pytest.mark.slow),
    pytest.param("course", 1.0, marks=pytest.mark.slow),
])
def test_disagreement_under_noise_is_below_one_percent(rule, sigma_p):
    """A seeded batch: at nominal noise (0.1 m, 0.1 m/s) and at 1 m both rules disagree in
    about 0.1-0.2 % of the conflicts (measured: 20 of 14,285 and 10-13 of 8,447 at seed 0)."""
    out = role_disagreement(role_rule=rule, position_noise_std_m=sigma_p, velocity_noise_std_m_s=0.1,
                            n=20_000, seed=0)
    assert out["n"] > 5000
    assert out["rate"] <= 0.01


def test_the_course_rule_is_immune_to_the_head_on_tie_and_falls_back_near_parallel():
    """Exactly head-on the reference rule's side is 0 and noise decides it; the course rule
    compares the two courses, 180 deg apart. Below course_rule_min_deg it is the reference rule."""
    cfg = legacy_vc(vertical_profile="step", role_rule="course")
    heading = np.deg2rad(40.0)
    c, s = np.cos(heading), np.sin(heading)
    rot = lambda x: np.stack([c * x[..., 0] - s * x[..., 1], s * x[..., 0] + c * x[..., 1]], axis=-1)  # noqa: E731
    enc = standard_encounter(np.array([180.0, 5.0]), np.array([11.0, 2.0]), speed_m_s=16.67)
    enc = Encounter(rot(enc.p_a), rot(enc.v_a), rot(enc.p_b), rot(enc.v_b))
    rng = np.random.default_rng(1)
    picks = []
    for _ in range(200):
        view_b = Encounter(enc.p_b, enc.v_b, enc.p_a + 0.1 * rng.standard_normal((2, 2)),
                           enc.v_a + 0.1 * rng.standard_normal((2, 2)))
        picks.append(a_takes_reference_role(decision_context(view_b, detection_range_m=np.array([11.0, 2.0]),
                                                             config=cfg), cfg))
    picks = np.array(picks)
    assert np.all(picks[:, 0])  # B (course 220 deg) > A (40 deg): B always takes the reference role
    ref = decision_context(enc.swapped(), detection_range_m=np.array([11.0, 2.0]), config=cfg).a_is_reference
    assert np.all(picks[:, 1] == ref[1])  # 5 deg apart: the reference rule, robust there


def test_bad_rule_names_and_noise_are_one_line_errors():
    with pytest.raises(ValueError, match="role_rule='coin' is not allowed; use one of reference, course"):
        legacy_vc(role_rule="coin")
    with pytest.raises(ValueError, match=r"course_rule_min_deg=95 is outside the allowed range \[0, 90\]"):
        legacy_vc(course_rule_min_deg=95.0)
    with pytest.raises(ValueError, match=r"position_noise_std_m=-1 is outside the allowed range \[0, 100\]"):
        role_disagreement(role_rule="reference", position_noise_std_m=-1.0, velocity_noise_std_m_s=0.1)
