"""Campaign runner: determinism, worker-count independence, failures, resume, storage."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import textwrap
import time

import numpy as np
import pandas as pd
import pytest

from ghvppc.campaign.cases import FixedGainCase
from ghvppc.campaign.dispersions import load_dispersions
from ghvppc.campaign.executors import ProcessExecutor, SerialExecutor
from ghvppc.campaign.runner import CampaignSpec, run_campaign
from ghvppc.campaign.storage import CampaignError, CampaignStore, open_series, read_runs
from ghvppc.campaign.worker import SeriesSpec

MASS = {
    "name": "mass-and-pitch-inertia",
    "parameter": [
        {"name": "mass", "key": "plant.uncertainty.mass.constant", "distribution": "uniform",
         "low": -0.2, "high": 0.2},
        {"name": "Jy", "key": "plant.uncertainty.Jy.constant", "distribution": "truncnormal",
         "std": 0.1, "low": -0.2, "high": 0.2},
    ],
}  # fmt: skip


def _case(**kw):
    d = load_dispersions(MASS)
    kw.setdefault("duration", 1.0)
    kw.setdefault("gains", {"fixed": 1.0, "soft": 0.5})
    return FixedGainCase(dispersions=d, **kw), d


def _spec(case, d, runs=8, seed=11, **kw):
    kw.setdefault("series", SeriesSpec(every=0.05))
    return CampaignSpec(case, tuple(case.controllers_default), runs, seed, d, **kw)


def _bound_store(root, spec, kept):
    """A store bound to a manifest of ``spec`` (2 workers) keeping series ``kept``, and it."""
    from ghvppc.campaign.runner import build_manifest

    store = CampaignStore(root)
    store.root.mkdir()
    manifest = build_manifest(spec, 2)
    store.write_manifest(manifest)
    store.bind(manifest)
    store.keep_series(kept, 2**20)
    return store, manifest


def _run(tmp_path, name, spec, executor=None, **kw):
    kw.setdefault("plots", False)
    return run_campaign(spec, tmp_path / name, executor or SerialExecutor(), **kw)


def test_seeded_campaign_is_reproducible_and_controllers_share_draws(tmp_path):
    case, d = _case()
    a = _run(tmp_path, "a", _spec(case, d, batch_size=3)).table
    b = _run(tmp_path, "b", _spec(case, d, batch_size=5)).table
    pd.testing.assert_frame_equal(a, b, check_exact=True)  # batching does not matter
    assert len(a) == 16 and list(a["controller"][:2]) == ["fixed", "soft"]
    per_run = a.groupby("run")[["draw.mass", "draw.Jy"]].nunique()
    assert (per_run == 1).all().all()  # every controller of run i sees the same draw
    assert a["draw.mass"].nunique() == 8
    c = _run(tmp_path, "c", _spec(case, d, seed=12)).table
    assert not np.allclose(a["draw.mass"], c["draw.mass"])


def test_draws_follow_the_seed_sequence_rule(tmp_path):
    case, d = _case(gains={"fixed": 1.0})
    table = _run(tmp_path, "a", _spec(case, d, runs=5, seed=3, series=None)).table
    children = np.random.SeedSequence(3).spawn(5)
    for i, child in enumerate(children):
        rng = np.random.default_rng(child)
        assert table.loc[i, "draw.mass"] == rng.uniform(-0.2, 0.2)


def test_worker_count_does_not_change_results(tmp_path):
    case, d = _case()
    serial = _run(tmp_path, "s", _spec(case, d, batch_size=2)).table
    pooled = _run(tmp_path, "p", _spec(case, d, batch_size=2), ProcessExecutor(2)).table
    pd.testing.assert_frame_equal(serial, pooled, check_exact=True)
    assert serial["success"].all()


def test_failures_are_recorded_and_the_campaign_completes(tmp_path):
    case, d = _case(gains={"fixed": 1.0}, faults={1: "raise", 2: "nan", 4: "exit"})
    res = _run(tmp_path, "f", _spec(case, d, runs=6, batch_size=3), ProcessExecutor(2))
    t = res.table.set_index("run")
    assert t.loc[1, "termination"] == "error" and "injected fault" in t.loc[1, "error"]
    assert t.loc[2, "termination"] == "nonfinite_control" and not t.loc[2, "finished"]
    assert t.loc[4, "termination"] == "worker_lost" and t.loc[4, "error"]
    ok = [0, 3, 5]
    assert t.loc[ok, "success"].all()
    assert not t.loc[[1, 2, 4], "success"].any()
    # the runs sharing a batch with the crash are unaffected (retried run by run)
    ref = _run(tmp_path, "r", _spec(case.__class__(dispersions=d, duration=1.0), d, runs=6))
    pd.testing.assert_frame_equal(
        res.table.loc[ok].reset_index(drop=True),
        ref.table.loc[ok].reset_index(drop=True),
        check_exact=True,
    )
    ds = open_series(res.path)
    e = ds["e_alpha"].sel(controller="fixed")
    assert np.isfinite(e.sel(run=0).values).all()
    assert np.isnan(e.sel(run=1).values).all() and np.isnan(e.sel(run=4).values).all()
    ds.close()


def test_resume_after_deleted_parts_matches_an_uninterrupted_campaign(tmp_path):
    case, d = _case()
    full = _run(tmp_path, "full", _spec(case, d, batch_size=2)).table
    part = _run(tmp_path, "part", _spec(case, d, batch_size=2))
    store = CampaignStore(part.path)
    for b in (1, 3):
        store.part_path(b).unlink()
    store.series_path(3).unlink()
    (part.path / "runs.parquet").unlink()
    (store.parts / ".part-00001.parquet.x.tmp").write_bytes(b"garbage of a killed writer")
    res = _run(tmp_path, "part", _spec(case, d, batch_size=2), resume=True)
    assert res.simulated == 4
    pd.testing.assert_frame_equal(full, res.table, check_exact=True)
    pd.testing.assert_frame_equal(full, read_runs(res.path), check_exact=True)
    assert not list(store.parts.glob(".*.tmp"))
    a, b = open_series(tmp_path / "full"), open_series(res.path)
    for v in a.data_vars:
        np.testing.assert_array_equal(a[v].values, b[v].values)
    a.close()
    b.close()


def test_resume_refuses_a_different_manifest_and_fresh_run_refuses_a_used_folder(tmp_path):
    case, d = _case()
    _run(tmp_path, "m", _spec(case, d, runs=2))
    with pytest.raises(CampaignError, match="already holds a campaign"):
        _run(tmp_path, "m", _spec(case, d, runs=2))
    with pytest.raises(CampaignError) as err:
        _run(tmp_path, "m", _spec(case, d, runs=3), resume=True)
    msg = str(err.value)
    assert "\n" not in msg and "runs: 2 in the manifest, now 3" in msg
    with pytest.raises(CampaignError, match="seed: 11 in the manifest, now 5"):
        _run(tmp_path, "m", _spec(case, d, runs=2, seed=5), resume=True)
    manifest = json.loads((tmp_path / "m" / "manifest.json").read_text())
    assert manifest["runs"] == 2 and manifest["controllers"] == ["fixed", "soft"]
    assert manifest["dispersions"]["name"] == "mass-and-pitch-inertia"
    assert manifest["package_version"]


_KILL_SCRIPT = """
import signal
import sys
import time
from pathlib import Path

# Ctrl-C as at a terminal, also when this test runs as a background job (a shell starts
# those with SIGINT ignored, and an ignored signal stays ignored across exec)
signal.signal(signal.SIGINT, signal.default_int_handler)

from ghvppc.campaign import storage
from ghvppc.campaign.cases import FixedGainCase
from ghvppc.campaign.dispersions import load_dispersions
from ghvppc.campaign.executors import SerialExecutor
from ghvppc.campaign.runner import CampaignSpec, run_campaign
from ghvppc.campaign.worker import SeriesSpec

# after the second checkpoint: announce it and wait for the signal (never finish first)
_write = storage.CampaignStore.write_batch
_count = [0]


def write_batch(self, *args, **kwargs):
    _write(self, *args, **kwargs)
    _count[0] += 1
    if _count[0] == 2:
        Path(sys.argv[2]).write_text("2")
        while True:
            time.sleep(0.05)


storage.CampaignStore.write_batch = write_batch
d = load_dispersions({MASS!r})
case = FixedGainCase(dispersions=d, duration=1.0, gains={{"fixed": 1.0, "soft": 0.5}})
spec = CampaignSpec(case, ("fixed", "soft"), 12, 11, d, series=SeriesSpec(every=0.05),
                    batch_size=1)
try:
    run_campaign(spec, sys.argv[1], SerialExecutor(), resume=True, plots=False)
except KeyboardInterrupt:
    sys.exit(130)
"""


def _start_and_signal(tmp_path, folder, sig):
    """Start the campaign child, wait for its second checkpoint (an observed file), signal it."""
    script = tmp_path / "campaign_child.py"
    script.write_text(textwrap.dedent(_KILL_SCRIPT.format(MASS=MASS)))
    flag = tmp_path / "checkpoint-2"
    proc = subprocess.Popen([sys.executable, str(script), str(folder), str(flag)])
    try:
        while not flag.exists():  # the event itself; the child blocks after writing it
            if proc.poll() is not None:
                raise AssertionError(f"campaign child ended early (rc {proc.returncode})")
            time.sleep(0.02)
        proc.send_signal(sig)
        return proc.wait(timeout=120)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()


@pytest.mark.parametrize("sig", [signal.SIGKILL, signal.SIGINT])
def test_killed_campaign_resumes_to_the_same_results(tmp_path, sig):
    case, d = _case()
    spec = _spec(case, d, runs=12, batch_size=1)
    full = _run(tmp_path, "full", spec).table
    folder = tmp_path / "killed"
    rc = _start_and_signal(tmp_path, folder, sig)
    assert rc == (-signal.SIGKILL if sig == signal.SIGKILL else 130)
    done = CampaignStore(folder).done_batches()
    if sig == signal.SIGKILL:
        assert done == {0, 1}
    else:
        # the interrupt also writes the batches finished but held for the write path's
        # warm-up (how many depends on when the warm-up finished): in order from 0
        assert {0, 1} <= done and done == set(range(len(done)))
    for f in (folder / "parts").glob("part-*.parquet"):
        pd.read_parquet(f)  # every part on disk is complete
    res = _run(tmp_path, "killed", spec, resume=True)
    assert res.simulated == 12 - len(done)
    pd.testing.assert_frame_equal(full, res.table, check_exact=True)


def test_summary_files(tmp_path):
    case, d = _case()
    res = _run(tmp_path, "s", _spec(case, d, runs=4), plots=True)
    text = (res.path / "summary.md").read_text()
    assert "| fixed | success | 4 / 4 | 1.000 | [0.510, 1.000] |" in text
    assert (res.path / "plots" / "error_envelopes.png").stat().st_size > 0
    assert (res.path / "plots" / "metric_distributions.png").stat().st_size > 0
    summ = json.loads((res.path / "summary.json").read_text())
    p = [r for r in summ["percentiles"] if r["controller"] == "soft" and r["metric"] == "alpha.iae"]
    vals = res.table.loc[res.table["controller"] == "soft", "alpha.iae"].to_numpy()
    assert p[0]["p50"] == pytest.approx(float(np.median(vals)))


def test_series_are_decimated_and_lazy(tmp_path):
    case, d = _case()
    res = _run(tmp_path, "z", _spec(case, d, runs=4, batch_size=2))
    ds = open_series(res.path)
    assert dict(ds.sizes) == {"run": 4, "controller": 2, "time": 21}
    assert ds["e_alpha"].chunks is not None  # dask-backed
    np.testing.assert_allclose(ds["time"].values, np.arange(21) * 0.05, atol=1e-12)
    assert ds["e_alpha"].attrs["units"] == "rad"
    assert ds["e_alpha"].dtype == np.float32
    ds.close()


def test_scenario_case_on_a_packaged_scenario(tmp_path):
    pytest.importorskip("ghvppc.simulate.api")
    from ghvppc.campaign.cases import ScenarioCase
    from ghvppc.scenarios.loader import load_scenario

    try:
        sc = load_scenario("paper-pitch-step", {"duration": 3.0})
    except Exception as exc:  # pragma: no cover - scenario layer not there
        pytest.skip(f"packaged scenario unavailable: {exc}")
    disp = load_dispersions("paper-reentry")
    case = ScenarioCase(sc, disp)
    spec = CampaignSpec(case, ("lqr",), 3, 5, disp, series=SeriesSpec(every=0.1))
    res = run_campaign(spec, tmp_path / "sc", SerialExecutor(), plots=False)
    t = res.table
    assert list(t["termination"]) == ["completed"] * 3
    assert {"alpha.iae", "draw.mass", "draw.Jz"} <= set(t.columns)
    assert t["draw.Jz"].between(-0.2, 0.2).all()
    # the drawn deviation really reaches the plant
    spec0 = case.build("lqr", {k[5:]: t.loc[0, k] for k in t.columns if k.startswith("draw.")})
    assert spec0.plant.uncertainty.mass.constant == t.loc[0, "draw.mass"]
    assert spec0.plant.uncertainty.Jz.constant == t.loc[0, "draw.Jz"]


def test_no_global_random_state_is_touched(tmp_path):
    # the legacy global generator is read here only to prove the campaign never draws from it
    before = np.random.get_state()[1].copy()  # noqa: NPY002
    case, d = _case(gains={"fixed": 1.0})
    _run(tmp_path, "g", _spec(case, d, runs=2, series=None))
    assert np.array_equal(before, np.random.get_state()[1])  # noqa: NPY002


def test_process_pool_is_shut_down_after_the_campaign(tmp_path):
    case, d = _case(gains={"fixed": 1.0})
    ex = ProcessExecutor(2)
    _run(tmp_path, "t", _spec(case, d, runs=2, series=None), ex)
    assert ex._pool is None
    assert os.path.isdir(tmp_path / "t" / "parts")


def _cli(args, capsys):
    from ghvppc.cli.main import main

    rc = main(args)
    captured = capsys.readouterr()
    return rc, captured.out, captured.err


def test_cli_campaign_and_its_errors(tmp_path, capsys):
    pytest.importorskip("ghvppc.cli.main")
    out = tmp_path / "cli"
    base = ["campaign", "paper-pitch-step", "--runs", "2", "--controllers", "lqr", "--set",
            "duration=1", "-j", "1", "--seed", "3", "--out", str(out), "-q",
            "--no-plots"]  # fmt: skip
    rc, stdout, _ = _cli(base, capsys)
    assert rc == 0, stdout
    assert len(pd.read_parquet(out / "runs.parquet")) == 2
    assert "success" in stdout
    rc, _, err = _cli([*base[:3], "3", *base[4:], "--resume"], capsys)
    assert rc == 2 and "runs: 2 in the manifest, now 3" in err and err.count("\n") == 1
    rc, _, err = _cli([*base, "--dispersions", "harsch"], capsys)
    assert rc == 2 and "did you mean 'harsh'" in err
    rc, _, err = _cli([*base[:5], "lqx", *base[6:]], capsys)
    assert rc == 2 and "lqx" in err


def test_cli_tolerance_short(tmp_path, capsys):
    pytest.importorskip("ghvppc.cli.main")
    out = tmp_path / "tol"
    rc, stdout, err = _cli(
        ["tolerance", "faithful-pitch-shock", "--disturbance", "shock", "--controllers", "nppc",
         "--set", "duration=8", "--recovery", "1.5", "--rel-tol", "0.1", "--out", str(out)],
        capsys,
    )  # fmt: skip
    assert rc == 0, err
    assert "survives = run completed" in stdout and "7.6 s" in stdout
    doc = json.loads((out / "tolerance.json").read_text())
    (row,) = doc["results"]
    assert row["controller"] == "nppc" and row["status"] == "converged"
    assert 1e6 < row["tolerance"] < 1e8 and row["hi"] - row["lo"] <= 0.1 * row["hi"]
    assert (out / "tolerance.png").stat().st_size > 0
    rc, _, err = _cli(["tolerance", "faithful-pitch-shock", "--disturbance", "M_z",
                       "--out", str(out)], capsys)  # fmt: skip
    assert rc == 2 and "no disturbance 'M_z'" in err


def test_a_folder_is_used_by_one_campaign_at_a_time(tmp_path):
    case, d = _case(gains={"fixed": 1.0})
    with CampaignStore(tmp_path / "l").locked():
        with pytest.raises(CampaignError, match="in use by another campaign process"):
            _run(tmp_path, "l", _spec(case, d, runs=2, series=None))
    assert _run(tmp_path, "l", _spec(case, d, runs=2, series=None)).simulated == 2


def test_rows_and_series_kept_in_memory_equal_the_files(tmp_path):
    """What the store keeps of the batches it wrote is what its files hold.

    The campaign's final table and its envelope figure read them instead of the
    files; a run that fails to build and one whose control goes non-finite (NaN
    series) are included, batches written out of order.
    """
    from ghvppc.campaign.draws import draw_run
    from ghvppc.campaign.worker import BatchTask, run_batch, series_grid

    case, d = _case(faults={1: "raise", 2: "nan"})
    spec = _spec(case, d, runs=6, batch_size=2)
    grid = series_grid(*case.timing(), spec.series.every)
    store, manifest = _bound_store(tmp_path / "m", spec, ("e_alpha", "e_mu"))
    for b in (2, 0, 1):
        runs = tuple(range(2 * b, 2 * b + 2))
        task = BatchTask(b, runs[::-1], tuple(draw_run(d, 11, i) for i in runs[::-1]), case,
                         spec.controllers, spec.series, grid)  # fmt: skip
        store.write_batch(run_batch(task), spec.controllers, range(2 * b, 2 * b + 2))
    files = CampaignStore(store.root)
    files.bind(manifest)
    kept = store.read_table(spec.controllers, batches=range(3))
    pd.testing.assert_frame_equal(kept, files.read_table(spec.controllers, batches=range(3)),
                                  check_exact=True)  # fmt: skip
    assert kept.loc[kept["run"] == 1, "termination"].eq("error").all()
    mem = store.memory_series(range(3), spec.controllers, grid)
    assert mem is not None and set(mem.data) == {"e_alpha", "e_mu"}
    with open_series(store.root, lazy=False) as ds:
        assert [int(r) for r in mem.runs] == [int(r) for r in ds["run"].values]
        assert list(mem.controllers) == list(ds["controller"].values)
        np.testing.assert_array_equal(mem.time, ds["time"].values)
        for v in mem.data:
            assert mem.data[v].dtype == ds[v].dtype == np.float32
            np.testing.assert_array_equal(mem.data[v], ds[v].values)  # NaN where NaN
        assert np.isnan(ds["e_alpha"].sel(run=2).values).any()
        as_ds = mem.to_dataset()
        for v in mem.data:
            np.testing.assert_array_equal(as_ds[v].values, ds[v].values)
    assert store.memory_series(range(4), spec.controllers, grid) is None  # batch 3: not here
    assert files.memory_series(range(3), spec.controllers, grid) is None  # wrote nothing
    small = CampaignStore(store.root)
    small.bind(manifest)
    small.keep_series(("e_alpha",), 1)  # over the limit: nothing kept, the files are read
    task = BatchTask(0, (0, 1), tuple(draw_run(d, 11, i) for i in (0, 1)), case,
                     spec.controllers, spec.series, grid)  # fmt: skip
    small.write_batch(run_batch(task), spec.controllers, range(0, 2))
    assert small.memory_series(range(1), spec.controllers, grid) is None


def _xarray_series_file(output, controllers, rr, ident):
    """A batch's series file as it was written through xarray (before Session 8)."""
    from ghvppc.campaign.storage import batch_dataset, series_digest

    ds = batch_dataset(output, controllers)
    ds = ds.assign_coords(run=ds["run"].astype(np.int32))
    ds.attrs.update(ghvppc_campaign=ident, ghvppc_batch=str(int(output.batch)),
                    ghvppc_runs=f"{rr.start}:{rr.stop}")  # fmt: skip
    ds.attrs["ghvppc_checksum"] = series_digest(ds)
    return bytes(ds.to_netcdf(None, engine="scipy", format="NETCDF3_64BIT"))


@pytest.mark.parametrize("controllers, n_runs", [(("nppc",), 1), (("nppc", "pid"), 3),
                                                 (("a", "dsmc", "é"), 4)])  # fmt: skip
@pytest.mark.parametrize("order", ["shuffled", "sorted"])
def test_series_file_is_the_bytes_xarray_wrote(controllers, n_runs, order):
    """The series file, written with scipy directly, is byte for byte xarray's file.

    Runs out of order (the file sorts them) or in order (the usual batch: no reordering
    copy), controller names of several lengths and a non-ASCII one, a NaN and a
    negative-NaN value, an all-NaN variable; so readers, ``--resume`` validation and
    the checksum see the very file they saw before.
    """
    from ghvppc.campaign.storage import encode_batch
    from ghvppc.campaign.worker import BatchOutput

    rng = np.random.default_rng(n_runs)
    runs = tuple(int(r) for r in rng.permutation(np.arange(20, 20 + n_runs)))
    if order == "sorted":
        runs = tuple(sorted(runs))
    elif n_runs > 1 and list(runs) == sorted(runs):
        runs = runs[::-1]
    shape = (n_runs, len(controllers), 11)
    series = {v: rng.standard_normal(shape).astype(np.float32)
              for v in ("e_alpha", "e_mu", "delta_e", "rho_upper_beta")}  # fmt: skip
    series["e_mu"][0, 0, 2] = np.float32(np.nan)
    series["e_mu"][0, 0, 3] = -np.float32(np.nan)
    series["delta_e"][:] = np.nan
    rows = [{"run": r, "controller": c, "termination": "completed"} for r in runs
            for c in controllers]  # fmt: skip
    out = BatchOutput(7, runs, rows, series, np.arange(11) * 0.1)
    rr = range(20, 20 + n_runs)
    got, _ = encode_batch(out, controllers, rr, "ident")
    assert got == _xarray_series_file(out, controllers, rr, "ident")


def test_run_order_is_the_stable_argsort_or_none_when_sorted():
    """``_run_order``: ``None`` exactly when the stable argsort is the identity."""
    from ghvppc.campaign.storage import _reorder, _run_order

    for runs in [(), (3,), (1, 2, 3), (1, 1, 2), (2, 1, 3), (5, 4, 4, 1), (0, 2, 1)]:
        order = _run_order(runs)
        expect = np.argsort(np.asarray(runs, dtype=np.int64), kind="stable")
        if order is None:
            assert np.array_equal(expect, np.arange(len(runs)))
        else:
            assert np.array_equal(order, expect)
            assert not np.array_equal(expect, np.arange(len(runs)))
        a = np.arange(len(runs) * 2.0).reshape(len(runs), 2)
        assert np.array_equal(_reorder(a, order), a[expect])


def test_envelope_figure_from_memory_is_the_figure_from_the_files(tmp_path):
    """The envelope figure of the kept series (plain arrays) equals that of the files."""
    from ghvppc.campaign.draws import draw_run
    from ghvppc.campaign.summary import plot_envelopes
    from ghvppc.campaign.worker import BatchTask, run_batch, series_grid

    case, d = _case(faults={2: "nan"})
    spec = _spec(case, d, runs=4, batch_size=2)
    grid = series_grid(*case.timing(), spec.series.every)
    store, _ = _bound_store(tmp_path / "m", spec, ("e_alpha", "e_beta", "e_mu"))
    for b in (0, 1):
        rr = range(2 * b, 2 * b + 2)
        task = BatchTask(b, tuple(rr), tuple(draw_run(d, 11, i) for i in rr), case,
                         spec.controllers, spec.series, grid)  # fmt: skip
        store.write_batch(run_batch(task), spec.controllers, rr)
    arrays = store.memory_series(range(2), spec.controllers, grid)
    assert arrays is not None and np.isnan(arrays.data["e_alpha"]).any()  # run 2: NaN
    a = plot_envelopes(arrays, tmp_path / "a.png")
    with open_series(store.root, lazy=False) as ds:
        b = plot_envelopes(ds, tmp_path / "b.png")
    assert a is not None and b is not None
    assert a.read_bytes() == b.read_bytes()


def test_metric_columns_are_the_float_columns_but_bookkeeping():
    """``metric_columns`` (read from ``table.dtypes``) == the per-column dtype test."""
    import pandas as pd

    from ghvppc.campaign.summary import _NON_METRICS, FLAGS, metric_columns

    table = pd.DataFrame({
        "run": np.arange(3, dtype=np.int64), "controller": ["a", "b", "a"],
        "termination_time": [1.0, 2.0, 3.0], "finished": [True, False, True],
        "in_bounds": pd.array([True, None, False], dtype="boolean"),
        "draw.mass": [0.1, 0.2, 0.3], "limits.rate": [1.0, 1.0, 1.0],
        "alpha.iae": [0.1, np.nan, 0.3], "alpha.n_outside": np.array([1, 2, 3]),
        "x.f32": np.array([1, 2, 3], dtype=np.float32),
        "x.ext": pd.array([1.0, None, 2.0], dtype="Float64"), "tracked_reason": ["", "x", ""],
    })  # fmt: skip
    want = [c for c in table.columns
            if not (c in _NON_METRICS or c in FLAGS or c.startswith(("draw.", "limits.")))
            and table[c].dtype.kind == "f"]  # fmt: skip
    assert metric_columns(table) == want == ["alpha.iae", "x.f32", "x.ext"]
