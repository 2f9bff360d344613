"""Dispersion files: validation messages, sampling, modes, seeding rule, Wilson intervals."""

from __future__ import annotations

import math

import numpy as np
import pytest

from ghvppc.campaign.dispersions import (
    DispersionError,
    check_keys,
    dispersion_names,
    get_path,
    load_dispersions,
)
from ghvppc.campaign.draws import draw_run, run_generator, run_seed_sequence
from ghvppc.campaign.summary import PERCENTILES, envelope_percentiles, rate_table, wilson_interval


def _one(**param):
    base = {"name": "p", "key": "plant.uncertainty.mass.constant"}
    return {"name": "t", "parameter": [{**base, **param}]}


def test_packaged_dispersions_load():
    assert {"paper-reentry", "harsh", "shock"} <= set(dispersion_names())
    paper = load_dispersions("paper-reentry")
    assert paper.names == ["mass", "Jx", "Jy", "Jz"]
    for p in paper.parameter:
        assert (p.distribution, p.low, p.high, p.mode) == ("uniform", -0.2, 0.2, "set")
    harsh = load_dispersions("harsh")
    eq28 = next(p for p in harsh.parameter if p.name == "eq28_amplitude")
    assert len(eq28.targets) == 6 and eq28.high <= 0.2


@pytest.mark.parametrize(
    ("data", "expected"),
    [
        (_one(distribution="uniform", lo=-1, high=1),
         "unknown key 'lo' in parameter 0 ('p'); did you mean 'low'?"),
        (_one(distribution="unifrm", low=-1, high=1),
         "parameter 0 ('p'): unknown distribution 'unifrm'; did you mean 'uniform'?"),
        (_one(low=-1, high=1), "parameter 0 ('p'): missing 'distribution'"),
        (_one(distribution="uniform", low=1, high=1), "uniform needs low < high"),
        (_one(distribution="normal", std=-1.0), "field 'std': Input should be greater than 0"),
        (_one(distribution="truncnormal", std=1.0, low=50.0, high=60.0), "zero mass"),
        ({"name": "t", "parametr": []}, "unknown key 'parametr'; did you mean 'parameter'?"),
        (_one(distribution="uniform", low=0, high=1, mode="mul"), "field 'mode'"),
        ({"name": "t", "parameter": [{"name": "p", "distribution": "constant", "value": 1}]},
         "give exactly one of 'key' or 'keys'"),
    ],
)  # fmt: skip
def test_validation_errors_are_one_line_with_hints(data, expected):
    with pytest.raises(DispersionError) as err:
        load_dispersions(data)
    msg = str(err.value)
    assert expected in msg
    assert "\n" not in msg


def test_duplicate_names_and_keys_are_rejected():
    p = {"key": "a", "distribution": "constant", "value": 1.0}
    with pytest.raises(DispersionError, match="names must be distinct"):
        load_dispersions({"name": "t", "parameter": [{"name": "x", **p}, {"name": "x", **p}]})
    with pytest.raises(DispersionError, match="one parameter only"):
        load_dispersions({"name": "t", "parameter": [{"name": "x", **p}, {"name": "y", **p}]})


def test_unknown_file_and_name(tmp_path):
    with pytest.raises(DispersionError, match="did you mean 'harsh'"):
        load_dispersions("harsch")
    with pytest.raises(DispersionError, match="does not exist"):
        load_dispersions(tmp_path / "missing.toml")
    bad = tmp_path / "bad.toml"
    bad.write_text("name = \n")
    with pytest.raises(DispersionError, match="invalid TOML"):
        load_dispersions(bad)


def test_keys_are_checked_against_the_scenario_data():
    base = {"plant": {"uncertainty": {"mass": {"constant": 0.0}}, "disturbances": [],
                      "aero_variant": "faithful"}}  # fmt: skip
    d = load_dispersions(
        {"name": "t", "parameter": [{"name": "m", "key": "plant.uncertainty.mass.constnt",
                                     "distribution": "uniform", "low": 0, "high": 1}]}
    )  # fmt: skip
    with pytest.raises(DispersionError, match="has no 'constnt'; did you mean 'constant'"):
        check_keys(d, base)
    d = load_dispersions(_one(key="plant.disturbances.0.amplitude", distribution="constant",
                              value=1.0))  # fmt: skip
    with pytest.raises(DispersionError, match="index 0 out of range"):
        check_keys(d, base)
    d = load_dispersions(_one(key="plant.aero_variant", distribution="constant", value=1.0))
    with pytest.raises(DispersionError, match="is not a number"):
        check_keys(d, base)
    d = load_dispersions(_one(key="shock.amplitude", distribution="constant", value=1.0))
    with pytest.raises(DispersionError, match="no shock sweep"):
        check_keys(d, base)
    assert get_path({"shock": {"amplitudes": [3.0, 4.0]}}, "shock.amplitude") == 3.0


def test_sampling_bounds_and_one_variate_per_parameter():
    d = load_dispersions(
        {"name": "t", "parameter": [
            {"name": "u", "key": "a", "distribution": "uniform", "low": -0.2, "high": 0.2},
            {"name": "n", "key": "b", "distribution": "normal", "mean": 1.0, "std": 0.5},
            {"name": "tn", "key": "c", "distribution": "truncnormal", "mean": 0.0, "std": 1.0,
             "low": 0.5, "high": 0.7},
            {"name": "k", "key": "d", "distribution": "constant", "value": 2.5},
            {"name": "after", "key": "e", "distribution": "uniform", "low": 0.0, "high": 1.0},
        ]}
    )  # fmt: skip
    rng = np.random.default_rng(0)
    draws = [d.sample(rng) for _ in range(500)]
    u = np.array([x["u"] for x in draws])
    tn = np.array([x["tn"] for x in draws])
    assert u.min() >= -0.2 and u.max() < 0.2
    assert tn.min() >= 0.5 and tn.max() <= 0.7
    assert all(x["k"] == 2.5 for x in draws)
    # five variates per draw, in file order: 'after' is the fifth uniform of the stream
    ref = np.random.default_rng(0)
    ref.uniform(-0.2, 0.2), ref.normal(1.0, 0.5), ref.uniform(), ref.uniform()
    assert draws[0]["after"] == ref.uniform(0.0, 1.0)
    # truncated normal against its analytic mean on [0.5, 0.7]
    from scipy.stats import truncnorm

    assert tn.mean() == pytest.approx(truncnorm(0.5, 0.7).mean(), abs=0.01)


def test_modes_set_add_scale():
    d = load_dispersions(
        {"name": "t", "parameter": [
            {"name": "s", "key": "x.a", "distribution": "constant", "value": 2.0},
            {"name": "p", "key": "x.b", "mode": "add", "distribution": "constant", "value": 2.0},
            {"name": "m", "keys": ["x.c", "x.d"], "mode": "scale", "distribution": "constant",
             "value": 2.0},
        ]}
    )  # fmt: skip
    base = {"x": {"a": 10.0, "b": 10.0, "c": 10.0, "d": -3.0}}
    ov = d.overrides({"s": 2.0, "p": 2.0, "m": 2.0}, base)
    assert ov == {"x.a": 2.0, "x.b": 12.0, "x.c": 20.0, "x.d": -6.0}


def test_run_generator_is_the_spawned_child():
    children = np.random.SeedSequence(2024).spawn(50)
    for i in (0, 1, 17, 49):
        a = np.random.default_rng(children[i]).random(4)
        b = run_generator(2024, i).random(4)
        assert np.array_equal(a, b)
        assert run_seed_sequence(2024, i).spawn_key == children[i].spawn_key
    d = load_dispersions("paper-reentry")
    assert draw_run(d, 7, 3) == draw_run(d, 7, 3)
    assert draw_run(d, 7, 3) != draw_run(d, 7, 4)
    with pytest.raises(ValueError):
        run_seed_sequence(1, -1)


@pytest.mark.parametrize(
    ("k", "n", "lo", "hi"),
    [
        (8, 10, 0.4901625, 0.9433178),  # Wilson (1927); e.g. Newcombe (1998) method 3
        (0, 10, 0.0, 0.2775328),  # z^2 / (n + z^2)
        (10, 10, 0.7224672, 1.0),
        (81, 263, 0.2553, 0.3662),  # Newcombe (1998), Table I example
    ],
)
def test_wilson_interval_known_values(k, n, lo, hi):
    a, b = wilson_interval(k, n)
    assert a == pytest.approx(lo, abs=1e-4)
    assert b == pytest.approx(hi, abs=1e-4)


def test_wilson_interval_edges_and_rate_table():
    assert wilson_interval(0, 0) == (0.0, 1.0)
    with pytest.raises(ValueError):
        wilson_interval(3, 2)
    import pandas as pd

    t = pd.DataFrame({
        "run": [0, 0, 1, 1], "controller": ["a", "b", "a", "b"],
        "finished": [True, True, True, False], "in_range": [True] * 4,
        "in_bounds": pd.array([None, True, None, False], dtype="boolean"),
        "success": [True, True, True, False],
    })  # fmt: skip
    r = rate_table(t, ["a", "b"]).set_index(["controller", "flag"])
    assert r.loc[("b", "success"), "k"] == 1 and r.loc[("b", "success"), "n"] == 2
    assert ("a", "in_bounds") not in r.index  # no PPC bounds for 'a'
    lo, hi = wilson_interval(1, 2)
    assert r.loc[("b", "in_bounds"), "ci_low"] == lo and math.isclose(
        r.loc[("b", "in_bounds"), "ci_high"], hi
    )


@pytest.mark.parametrize("runs", [1, 2, 3, 7, 64, 1001])
def test_envelope_percentiles_equal_nanpercentile(runs):
    """The envelope figure's percentiles: ``np.nanpercentile``'s numbers exactly.

    Columns without NaN (through ``np.percentile``) and with NaN (partly, wholly:
    a diverged run's series is NaN after its end), infinities, ties, a seeded
    random field (fixed seed: the same arrays on every run of the test).
    """
    import warnings

    rng = np.random.default_rng(runs)
    a = rng.standard_normal((runs, 40)) * 10.0 ** rng.integers(-6, 6, size=40)
    a[:, 3] = 1.25  # ties
    a[rng.random((runs, 40)) < 0.1] = np.inf
    a[:, 5] = -np.inf
    a[: runs // 2 + 1, 7:12] = np.nan  # partly NaN (wholly for one run)
    a[:, 20] = np.nan  # wholly NaN
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        want = np.nanpercentile(a, PERCENTILES, axis=0)
        got = envelope_percentiles(a)
        clean = a[:, :3]
        got_clean = envelope_percentiles(clean)
        want_clean = np.nanpercentile(clean, PERCENTILES, axis=0)
    assert got.shape == want.shape == (len(PERCENTILES), 40)
    np.testing.assert_array_equal(got, want)  # equal, NaN where NaN
    np.testing.assert_array_equal(got_clean, want_clean)


@pytest.mark.parametrize(
    ("param", "refused"),
    [
        # plant.uncertainty.mass.constant lies in (-0.9, 10): the ends of each support
        (dict(distribution="uniform", low=-0.95, high=0.2), "a draw of -0.95"),
        (dict(distribution="uniform", low=-0.2, high=10.0), None),  # [low, high): below 10
        (dict(distribution="uniform", low=-0.2, high=10.5), "a draw of 10.5"),
        (dict(distribution="truncnormal", std=0.1, low=-0.2, high=10.0), "a draw of 10"),
        (dict(distribution="constant", value=-0.9), "a draw of -0.9"),
        (dict(distribution="uniform", low=-0.5, high=2.0, mode="scale"), None),  # base 0
        (dict(distribution="uniform", low=-0.95, high=0.0, mode="add"), "a draw of -0.95"),
        (dict(distribution="normal", std=5.0), None),  # unbounded: the runs report
    ],
)
def test_a_support_outside_the_field_bounds_is_refused_before_any_run(param, refused):
    # a range reaching outside a field's bounds failed run after run (each recorded as a
    # failed simulation); now the campaign case is refused, naming parameter and value
    from ghvppc.campaign.cases import ScenarioCase
    from ghvppc.campaign.dispersions import dispersions_from_dict
    from ghvppc.scenarios.loader import load_scenario

    disp = dispersions_from_dict(_one(**param))
    sc = load_scenario("faithful-reentry")
    if refused is None:
        ScenarioCase(sc, disp)
        return
    with pytest.raises(DispersionError, match="parameter 'p'") as info:
        ScenarioCase(sc, disp)
    msg = str(info.value)
    assert refused in msg and "plant.uncertainty.mass.constant" in msg and "\n" not in msg


def test_the_packaged_dispersions_pass_the_support_check():
    from ghvppc.campaign.cases import ScenarioCase
    from ghvppc.scenarios.loader import load_scenario

    for disp, scenario in (("paper-reentry", "faithful-reentry"), ("harsh", "faithful-reentry"),
                           ("shock", "paper-pitch-shock")):  # fmt: skip
        ScenarioCase(load_scenario(scenario), load_dispersions(disp))
