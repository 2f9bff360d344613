"""Scenario files, the Scenario model, the loader and its dotted overrides."""

from __future__ import annotations

import math
import shutil
from pathlib import Path

import numpy as np
import pytest

from ghvppc.scenarios.config import Scenario, sweep_label
from ghvppc.scenarios.loader import (
    ScenarioError,
    apply_overrides,
    load_scenario,
    parse_assignments,
    parse_value,
    tuned_scenario,
)
from ghvppc.scenarios.registry import PAPER_ORDER, load_all, packaged_path, scenario_names


def test_packaged_scenarios_all_validate_and_share_the_paper_setup() -> None:
    names = scenario_names()
    assert names[: len(PAPER_ORDER)] == list(PAPER_ORDER)
    for sc in load_all():
        assert packaged_path(sc.name).stem == sc.name
        assert sc.plant.aero_variant == sc.family
        assert (sc.initial.V, sc.initial.h) == (4590.0, 33000.0)
        assert sc.initial.alpha_deg == sc.initial.beta_deg == sc.initial.mu_deg == 0.0
        assert sc.initial.trim
        assert (sc.dt, sc.integrator, sc.prefilter_tau) == (0.005, "rk4", 0.3)
        assert (sc.plant.actuators.limit_deg, sc.plant.actuators.rate_limit) == (20.0, 10.0)
        assert sc.description and "\n" not in sc.description
        assert sc.notes.strip()


def test_paper_reentry_commands_and_uncertainty() -> None:
    sc = load_scenario("paper-reentry")
    cp = sc.commands
    assert cp.value_deg("alpha", 1.0) == 0.0
    assert cp.value_deg("alpha", 5.5) == pytest.approx(9.0)  # +2 deg/s from 1 s
    assert cp.value_deg("alpha", 20.0) == 18.0
    assert cp.value_deg("alpha", 30.0) == pytest.approx(13.0)  # -1 deg/s
    assert cp.value_deg("alpha", 99.0) == 8.0
    assert cp.value_deg("mu", 57.0) == pytest.approx(-7.0)
    assert cp.value_deg("mu", 85.0) == pytest.approx(-4.0)  # +2 deg/s from -14 at 80 s
    assert cp.value_deg("mu", 95.0) == 6.0
    assert sc.random_uncertainty.structural_spread == 0.2
    assert sc.plant.uncertainty.Cm.amplitude == 0.1
    assert sc.plant.uncertainty.Cm.phase == pytest.approx(1.2 * math.pi)
    assert set(sc.controllers) == {"nppc", "ppc", "dsmc", "pid"}


def test_step_table_has_a_jump_and_radians() -> None:
    sc = load_scenario("paper-pitch-step")
    times, values = sc.commands.table()
    assert np.all(np.diff(times) > 0)
    k = int(np.searchsorted(times, 2.0))
    assert times[k] == 2.0 and values[k, 0] == pytest.approx(math.radians(5.0))
    assert values[k - 1, 0] == 0.0 and times[k - 1] == pytest.approx(2.0, abs=1e-8)
    assert sc.commands.steps() == [("alpha", 2.0, 5.0)]


def test_shock_scenarios_sweep() -> None:
    sc = load_scenario("paper-pitch-shock")
    assert sc.is_sweep and len(sc.sweep_values()) >= 3
    assert sc.shock is not None and sc.shock.channel == "M_y" and sc.shock.t0 == 6.0
    assert sweep_label(1.5e7) == "shock_15MNm"
    assert load_scenario("paper-pitch-step").sweep_values() == (None,)


@pytest.mark.parametrize(
    ("text", "value"),
    [("20", 20), ("0.1", 0.1), ("true", True), ("[1, 2]", [1, 2]), ("abc", "abc"), ('"x"', "x")],
)
def test_parse_value_coerces_toml_values(text: str, value: object) -> None:
    assert parse_value(text) == value


def test_overrides_set_nested_values_and_coerce() -> None:
    sc = load_scenario(
        "paper-pitch-step",
        ["plant.uncertainty.mass.constant=0.1", "duration=20", "commands.alpha_deg.2.1=3"],
    )
    assert sc.plant.uncertainty.mass.constant == 0.1
    assert sc.duration == 20.0
    assert sc.commands.alpha_deg[2] == (2.0, 3.0)
    again = load_scenario("paper-pitch-step", {"plant.uncertainty.mass.constant": "0.1"})
    assert again.plant.uncertainty.mass.constant == 0.1
    base = {"a": {"b": 1}}
    assert apply_overrides(base, {"a.c": 2}) == {"a": {"b": 1, "c": 2}}
    assert base == {"a": {"b": 1}}


def test_a_quoted_override_stays_a_string() -> None:
    # a key=value string is parsed once: '2024' is text (a second parse made it 2024)
    sc = load_scenario("paper-pitch-step", ["description='2024'", 'notes="[1, 2]"'])
    assert sc.description == "2024" and sc.notes == "[1, 2]"
    assert load_scenario("paper-pitch-step", {"duration": "3"}).duration == 3.0  # API: parsed


@pytest.mark.parametrize(
    ("assignment", "fragments"),
    [
        ("durration=3", ["unknown key 'durration'", "did you mean 'duration'"]),
        ("plant.uncertanty.mass.constant=0.1", ["did you mean 'uncertainty'"]),
        ("plant.uncertainty.mass.constnt=0.1", ["did you mean 'constant'"]),
        ("duration=abc", ["duration", "not a number"]),
        ("dt=-1", ["dt", "greater than 0"]),
        ("duration=-5", ["duration"]),
        ("plant.actuators.limit_deg=200", ["limit_deg"]),
        ("controllers=['nppcc']", ["unknown controller 'nppcc'", "did you mean 'nppc'"]),
        ("commands.alpha_deg=[[0, 0], [2, 99]]", ["alpha", "40"]),
        ("commands.alpha_deg=[[3, 0], [2, 1]]", ["non-decreasing"]),
        ("commands.alpha_deg.9.1=3", ["out of range"]),
        ("duration.x=3", ["not a table"]),
        ("controller_params.nppx.a=1", ["unknown controller 'nppx'", "did you mean 'nppc'"]),
        ("duration=0.01", ["at least 10 steps"]),
    ],
)
def test_bad_overrides_give_one_line_errors(assignment: str, fragments: list[str]) -> None:
    with pytest.raises(ScenarioError) as info:
        load_scenario("paper-pitch-step", [assignment])
    msg = str(info.value)
    assert "\n" not in msg
    for frag in fragments:
        assert frag in msg


def test_bad_assignment_syntax() -> None:
    with pytest.raises(ScenarioError, match="key=value"):
        parse_assignments(["duration"])
    with pytest.raises(ScenarioError, match="empty path"):
        parse_assignments(["plant..earth=flat"])


def test_unknown_scenario_name_suggests_closest() -> None:
    with pytest.raises(ScenarioError, match="did you mean 'paper-pitch-step'"):
        load_scenario("paper-pitch-stp")


def test_user_file_copy_edit_and_errors(tmp_path: Path) -> None:
    src = packaged_path("paper-pitch-step")
    mine = tmp_path / "mine.toml"
    shutil.copy(src, mine)
    text = mine.read_text().replace("duration = 15.0", "duration = 4.0")
    mine.write_text(text.replace('name = "paper-pitch-step"', 'name = "my-step"'))
    sc = load_scenario(mine)
    assert (sc.name, sc.duration) == ("my-step", 4.0)
    bad = tmp_path / "bad.toml"
    bad.write_text("bogus_key = 1\n" + text)
    with pytest.raises(ScenarioError, match="unknown key 'bogus_key'"):
        load_scenario(bad)
    broken = tmp_path / "broken.toml"
    broken.write_text("name = \n")
    with pytest.raises(ScenarioError, match="invalid TOML"):
        load_scenario(broken)
    with pytest.raises(ScenarioError, match="does not exist"):
        load_scenario(tmp_path / "missing.toml")


def test_scenario_model_is_frozen_and_strict() -> None:
    sc = load_scenario("paper-pitch-step")
    with pytest.raises(Exception):  # noqa: B017 - pydantic's frozen-instance error
        sc.duration = 3.0  # type: ignore[misc]
    data = sc.model_dump(mode="json")
    assert Scenario.model_validate(data) == sc


def test_tuned_scenario_merges_per_controller_and_revalidates() -> None:
    base = load_scenario("faithful-pitch-step", {"controller_params.pid.kp_angle": [1.0, 2.0, 3.0]})
    tuned = tuned_scenario(
        base,
        {"pid": {"ki_angle": [4.0, 5.0, 6.0]}, "dsmc": {}},
        controllers=["pid"],
        name="pid-tuned",
    )
    # nested merge: the scenario's own pid override survives next to the tuned one
    assert tuned.controller_params["pid"] == {
        "kp_angle": [1.0, 2.0, 3.0],
        "ki_angle": [4.0, 5.0, 6.0],
    }
    assert tuned.controllers == ("pid",) and tuned.name == "pid-tuned"
    assert tuned.model_dump(
        exclude={"controller_params", "controllers", "name"}
    ) == base.model_dump(exclude={"controller_params", "controllers", "name"})
    assert tuned_scenario(base, {}) == base
    # the result is validated again (built-in parameters themselves are checked
    # when the run is built; an unknown controller is a scenario error)
    with pytest.raises(ScenarioError, match="did you mean 'pid'") as err:
        tuned_scenario(base, {"pidd": {"kp_angle": [1.0, 1.0, 1.0]}})
    assert "\n" not in str(err.value)
