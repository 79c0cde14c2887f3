"""Caveats the tables carry with their numbers: a Shapley effect whose interval lies below zero
is flagged (the other caveats are tested beside their estimators: regional sensitivity and
delta in test_regional.py, the intervals of probabilities in test_intervals.py)."""

import numpy as np
import pandas as pd

from sfuq.analyses.shapley import NEGATIVE_FLAG, flag_negative, summary_lines


def test_a_shapley_interval_below_zero_is_flagged():
    # the correlated study's drag share of delta-v: stage_reliability -0.023 [-0.047, -0.0003]
    eff = pd.DataFrame({
        "output": "drag_fraction_0.5ME_10bar",
        "parameter": ["drag_coefficient", "stage_reliability", "isp_upper", "thrust_to_weight"],
        "Sh": [0.5617, -0.0231, 0.0097, 0.0],
        "Sh_low": [0.5392, -0.0465, -0.0135, 0.0],
        "Sh_high": [0.5849, -0.0003, 0.0323, 0.0],
    })
    got = flag_negative(eff)
    assert list(got["flag"]) == ["", NEGATIVE_FLAG, "", ""]  # zero itself is not below zero
    assert "cannot be negative" in NEGATIVE_FLAG
    pd.testing.assert_frame_equal(got.drop(columns="flag"), eff)  # no other number moves
    nan = flag_negative(eff.assign(Sh_high=np.nan))
    assert (nan["flag"] == "").all()  # undefined (constant output): not flagged
    assert summary_lines({"shapley": got.assign(description="drag share")})
