"""The vertical settings the tests were written with: the defaults before they became the committed
model's (``VerticalEncounterConfig``'s docstring). A test that means them says so here."""

from drake_ca.core.config import VerticalEncounterConfig

LEGACY = dict(altitude_band_m=10.0, vertical_profile="bump", role_rule="reference", course_rule_min_deg=10.0,
              conflict_margin_m=0.0)
"""The settings whose defaults changed, at their earlier values."""


def legacy_vc(**settings) -> VerticalEncounterConfig:
    """``VerticalEncounterConfig(**settings)`` with the earlier defaults under them."""
    return VerticalEncounterConfig(**{**LEGACY, **settings})
