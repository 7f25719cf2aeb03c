import json

import pytest
import yaml

from epizoo.config import PRESETS, Scenario, from_dict, from_json, from_yaml, make_scenario


@pytest.mark.parametrize("name", sorted(PRESETS))
def test_presets_round_trip_json_and_yaml(name):
    s = PRESETS[name]
    assert from_json(s.to_json()) == s
    assert from_yaml(s.to_yaml()) == s
    assert from_dict(json.loads(json.dumps(s.to_dict()))) == s


def test_inf_comm_radius_round_trips():
    s = make_scenario("hetero", comm_radius=float("inf"))
    assert from_yaml(s.to_yaml()).robots.comm_radius == float("inf")


def test_override_by_bare_field_name_reaches_the_nested_spec():
    s = make_scenario("hetero", n_robots=6, n_faults=2, width=40.0)
    assert (s.robots.n_robots, s.faults.n_faults, s.world.width) == (6, 2, 40.0)
    assert s.robots.kinds == PRESETS["hetero"].robots.kinds  # untouched fields kept


def test_unknown_keyword_raises_type_error_naming_allowed():
    with pytest.raises(TypeError, match="n_robot.*allowed.*n_robots"):
        make_scenario("hetero", n_robot=3)
    with pytest.raises(TypeError, match="bogus"):
        from_dict({"world": {"bogus": 1}})


@pytest.mark.parametrize(
    "overrides, match",
    [
        (dict(required_robots=(4, 4), n_robots=3), "required_robots"),
        (dict(prior="maybe"), "prior.*allowed"),
        (dict(n_faults=9, n_robots=2), "n_faults"),
        (dict(home=(80.0, 2.0)), "home"),
        (dict(kinds=("tank",)), "kinds"),
        (dict(fault_factors=(1.5,)), "fault_factors"),
        (dict(n_tasks=20, max_tasks=4), "max_tasks"),
    ],
)
def test_impossible_scenarios_raise_value_error(overrides, match):
    with pytest.raises(ValueError, match=match):
        make_scenario("multi_task", **overrides)


def test_unknown_preset_lists_presets():
    with pytest.raises(ValueError, match="allowed.*hetero"):
        make_scenario("nope")


def test_scenario_is_frozen_and_replace_validates():
    s = make_scenario("coverage")
    with pytest.raises(AttributeError):
        s.name = "x"  # type: ignore[misc]
    assert isinstance(s.replace(n_robots=3), Scenario)
    with pytest.raises(ValueError):
        s.replace(n_robots=0)
    assert yaml.safe_load(s.to_yaml())["robots"]["n_robots"] == 2


def test_command_line_overrides_are_literals_or_strings():
    from epizoo.config import make_scenario, parse_overrides

    got = parse_overrides(["n_robots=5", "hypotheses=(1.0, 0.5)", "progress=proportional",
                           "observe_intent=True"])
    assert got == {"n_robots": 5, "hypotheses": (1.0, 0.5), "progress": "proportional",
                   "observe_intent": True}
    assert make_scenario("laptop", **got).robots.n_robots == 5
