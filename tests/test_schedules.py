import itertools
import pickle

import pytest

from sb3_edsac.schedules import ConstantSchedule, CosineSchedule, LinearSchedule, as_schedule, cosine_schedule


def test_cosine_schedule_endpoints_and_midpoint():
    s = cosine_schedule(8e-5, 4e-5)
    assert s(1.0) == pytest.approx(8e-5)
    assert s(0.0) == pytest.approx(4e-5)
    assert s(0.5) == pytest.approx(6e-5)
    # monotone decreasing as training progresses
    values = [s(1 - k / 10) for k in range(11)]
    assert all(a >= b for a, b in itertools.pairwise(values))


def test_schedules_are_picklable():
    for s in (cosine_schedule(1.0, 0.5), LinearSchedule(3.0), ConstantSchedule(2.0)):
        assert pickle.loads(pickle.dumps(s)) == s


@pytest.mark.parametrize(
    "text, expected_start, expected_end",
    [("cos_8e-5_4e-5", 8e-5, 4e-5), ("lin_1e-3", 1e-3, 0.0), ("3e-4", 3e-4, 3e-4)],
)
def test_string_forms(text, expected_start, expected_end):
    s = as_schedule(text)
    assert s(1.0) == pytest.approx(expected_start)
    assert s(0.0) == pytest.approx(expected_end)


def test_callable_passes_through_and_float_is_constant():
    def f(p):
        return p * 2

    assert as_schedule(f) is f
    assert isinstance(as_schedule(0.1), ConstantSchedule)
    assert isinstance(as_schedule("cos_1_0"), CosineSchedule)


@pytest.mark.parametrize("bad", ["cos_1", "lin_x", "exp_1_2", "", True])
def test_malformed_values_name_the_key(bad):
    with pytest.raises(ValueError, match="actor_learning_rate"):
        as_schedule(bad, "actor_learning_rate")
