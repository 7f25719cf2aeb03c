"""Fuzzed scenario overrides: every bad value is a TypeError/ValueError naming the field, the
value and the allowed range; every accepted one builds a world or says why this map cannot
be drawn (issue 15, bad input)."""

from __future__ import annotations

import math

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from epizoo.config import RANGES, field_names, make_scenario
from epizoo.core.world import build_world

FIELDS = sorted(field_names())
NUMBERS = st.one_of(
    st.sampled_from([0, 1, 2, 3, -1, -3, 0.5, 2.5, 1e-4, 1e4, 1e9, -1e9, 1e300,
                     math.inf, -math.inf, math.nan]),
    st.integers(-10**6, 10**6), st.floats(allow_nan=True, allow_infinity=True))
SCALARS = st.one_of(NUMBERS, st.booleans(), st.none(), st.text(max_size=4),
                    st.sampled_from(["3", "inf", "ugv", "free", "crop"]))
VALUES = st.one_of(SCALARS, st.tuples(NUMBERS, NUMBERS), st.tuples(NUMBERS),
                   st.lists(SCALARS, max_size=3).map(tuple), st.just(()),
                   st.dictionaries(st.sampled_from(["width", "n_robots"]), NUMBERS, max_size=1))


def _check(field: str, value) -> None:
    try:
        spec = make_scenario("laptop", **{field: value})
    except (TypeError, ValueError) as e:
        msg = str(e)
        assert field in msg or (field in ("width", "height", "cell_size") and "cells" in msg), msg
        assert "allowed" in msg, msg
        return
    # Accepted: it must hold the value (coerced) and build a world without error.
    section = field_names()[field]
    got = getattr(getattr(spec, section), field)
    coerced = isinstance(value, int) or value in ("inf", "-inf")  # YAML/JSON spellings
    assert got == value or (coerced and got == float(value)) or field == "layout", (got, value)
    try:  # a map drawn from it may still be impossible (e.g. no room for the tasks)
        build_world(spec, seed=0)
    except ValueError as e:
        assert "allowed" in str(e), e


@settings(max_examples=300, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(field=st.sampled_from(FIELDS), value=VALUES)
def test_any_override_is_accepted_and_builds_or_is_refused_by_name(field, value):
    _check(field, value)


@pytest.mark.parametrize("field, value, error", [
    ("sensing_radius", math.inf, ValueError), ("sensing_radius", 1e4, ValueError),
    ("width", math.inf, ValueError), ("ugv_speed", math.inf, ValueError),
    ("noise_std", math.inf, ValueError), ("dt", 1e9, ValueError),
    ("layout", (), TypeError), ("n_robots", "3", TypeError), ("n_robots", 2.5, TypeError),
    ("n_robots", True, TypeError), ("work", math.inf, ValueError),
    ("time_penalty", math.inf, ValueError), ("mission_bonus", math.nan, ValueError),
    ("task_reward", math.nan, ValueError), ("home_radius", -3, ValueError),
    ("world", 5, TypeError),
])
def test_the_reported_bad_values_are_refused_naming_field_value_and_range(field, value, error):
    with pytest.raises(error, match=rf"{field}.*allowed") as info:
        make_scenario("multi_task", **{field: value})
    assert repr(value) in str(info.value) or str(float(value)) in str(info.value) \
        or field == "dt"


def test_a_partial_section_dict_overrides_only_its_fields():
    s = make_scenario("multi_task", world={"width": 10})
    assert s.world.width == 10.0 and s.world.height == make_scenario("multi_task").world.height


def test_every_ranged_field_exists():
    assert set(RANGES) <= set(FIELDS)
