"""One bound per sensing quantity (issue 23, item 4): every model of a sensor takes its bounds
from ``drake_ca.core.sensing.BOUNDS``, so a value one accepts the others accept too."""

from __future__ import annotations

import numpy as np
import pytest

from drake_ca.core.errors import interval
from drake_ca.core.required_range import SensorModel
from drake_ca.core.sensing import BOUNDS, SensorConfig, SensorDistribution, check_setting
from drake_ca.evaluation.coherence import role_disagreement
from drake_ca.evaluation.late_recovery import late_recoveries
from tests.legacy_vc import legacy_vc

SHARED = {
    "position_noise_std_m": (SensorConfig, SensorDistribution, SensorModel),
    "velocity_noise_std_m_s": (SensorConfig, SensorDistribution, SensorModel),
    "latency_s": (SensorConfig, SensorDistribution, SensorModel),
    "dropout_probability": (SensorConfig, SensorDistribution),
    "position_bias_std_m": (SensorDistribution,),
    "velocity_bias_std_m_s": (SensorDistribution,),
}


@pytest.mark.parametrize("name", sorted(SHARED))
def test_every_sensor_model_has_the_one_bound(name):
    lo, hi = BOUNDS[name]
    inside = hi if name != "dropout_probability" else 0.5
    for cls in SHARED[name]:
        cls(**{name: inside})
        for bad in (lo - 1.0, hi + 1.0):
            with pytest.raises(ValueError) as err:
                cls(**{name: bad})
            shown = interval(lo, hi, high_open=name == "dropout_probability")
            assert str(err.value).startswith(f"{name}=") and str(err.value).endswith(shown)


def test_the_measurements_check_the_same_bounds():
    hi = BOUNDS["position_noise_std_m"][1]
    with pytest.raises(ValueError, match=rf"position_noise_std_m=101 is outside the allowed range \[0, {hi:g}\]"):
        role_disagreement(role_rule="course", position_noise_std_m=101.0, velocity_noise_std_m_s=0.1)
    with pytest.raises(ValueError, match=r"latency_s=6 is outside the allowed range \[0, 5\]"):
        late_recoveries(legacy_vc(), latency_s=6.0)


def test_check_setting_names_the_setting_and_its_range():
    assert check_setting("latency_s", 0.05) == 0.05
    with pytest.raises(ValueError, match=r"^nominal\.r_req_latency_s=9 is outside the allowed range \[0, 5\]$"):
        check_setting("r_req_latency_s", 9.0, where="nominal.", quantity="latency_s")
    with pytest.raises(ValueError, match=r"^sensor_period_s=0 is outside the allowed range \(0, 0.01\]$"):
        check_setting("sensor_period_s", 0.0)
    with pytest.raises(ValueError, match=r"^dropout_probability=1 is outside the allowed range \[0, 1\)$"):
        check_setting("dropout_probability", 1.0)


def test_r_req_takes_a_continuous_sensor_but_no_slower_one_than_a_flight():
    assert SensorModel(sensor_period_s=0.0).sensor_period_s == 0.0
    with pytest.raises(ValueError, match=r"sensor_period_s=0.02 is outside the allowed range \(0, 0.01\]"):
        SensorModel(sensor_period_s=0.02)


def test_a_distribution_draws_the_sensor_of_one_encounter():
    dist = SensorDistribution(position_noise_std_m=0.1, latency_s=0.05, position_bias_std_m=0.2,
                              velocity_bias_std_m_s=0.5, dropout_probability=0.1)
    unit = np.array([1.0, -2.0, 0.5, 3.0])
    sensor = dist.draw(seed=7, position_bias_unit=unit[0:2], velocity_bias_unit=unit[2:4])
    assert sensor == SensorConfig(position_noise_std_m=0.1, latency_s=0.05, dropout_probability=0.1, seed=7,
                                  position_bias_m=(0.2, -0.4), velocity_bias_m_s=(0.25, 1.5))
