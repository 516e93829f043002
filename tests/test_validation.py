"""``finite_float``: the bounds are exclusive / inclusive as named, and the message names the key and the value."""

from __future__ import annotations

import pytest

from sb3_edsac.dsac.dsac import check_risk_coef
from sb3_edsac.reward_scaling import check_reward_scale
from sb3_edsac.validation import finite_float


def test_bounds_and_conversion():
    assert finite_float("x", "2.5") == 2.5 and finite_float("x", -3) == -3.0
    assert finite_float("x", 0.0, at_least=0.0) == 0.0  # inclusive
    with pytest.raises(ValueError, match=r"x must be a finite float > 0, got 0\.0"):
        finite_float("x", 0.0, above=0.0)  # exclusive
    assert check_risk_coef(0) == 0.0 and check_reward_scale(0.01) == 0.01


@pytest.mark.parametrize("bad", [float("nan"), float("inf"), "abc", None, True, [1.0]])
def test_bad_values_are_refused_naming_key_and_value(bad):
    with pytest.raises(ValueError, match=r"reward_scale must be a finite float > 0 \(dimensionless\), got "):
        check_reward_scale(bad)
    with pytest.raises(ValueError, match="risk_coef must be a finite float >= 0"):
        check_risk_coef(bad)
