"""Boundary-refinement sampling of flyability samples."""

import numpy as np
import pytest

from drake_ca.flyability.features import peak_planned_derivatives
from drake_ca.flyability.samples import (
    BOUNDARY_ACCEL_BAND_M_S2,
    default_csv_path,
    draw_boundary_parameters,
    generate,
)


@pytest.mark.parametrize("strategy", ["dc", "sc"])
def test_boundary_draws_lie_in_the_band_and_are_deterministic(strategy):
    a = draw_boundary_parameters(strategy, 200, np.random.default_rng(3))
    b = draw_boundary_parameters(strategy, 200, np.random.default_rng(3))
    assert a == b and len(a) == 200
    assert [p["index"] for p in a] == list(range(200))
    acc, _ = peak_planned_derivatives(strategy, *(np.array([p[k] for p in a]) for k in ("v1_m_s", "magnitude", "tau_s")))
    lo, hi = BOUNDARY_ACCEL_BAND_M_S2
    assert np.all((acc >= lo) & (acc <= hi))


def test_boundary_csv_name_and_bad_sampling(tmp_path):
    assert default_csv_path("dc", tmp_path, "boundary").name == "flyability_dc_boundary.csv"
    assert default_csv_path("sc", tmp_path).name == "flyability_sc.csv"
    with pytest.raises(ValueError, match="sampling='edge'"):
        generate("dc", 1, out=False, sampling="edge", progress=False)


def test_veto_labels_add_the_margin():
    from drake_ca.flyability.fit import veto_labels

    data = {
        "label": np.array([0, 0, 0, 1, 1]),
        "max_tracking_error_m": np.array([0.1, 0.26, 0.354, 0.36, np.nan]),
    }
    np.testing.assert_array_equal(veto_labels(data, 0.1), [False, True, True, True, True])
    np.testing.assert_array_equal(veto_labels(data, 0.0), [False, False, False, True, True])
