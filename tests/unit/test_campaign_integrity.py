"""A campaign folder never serves foreign data: every part and series file proves it belongs.

Each case of issue #10 damages a finished campaign folder and checks that the
folder is refused (no manifest) or that ``resume`` recomputes what does not
belong and ends with exactly the clean table and series.
"""

from __future__ import annotations

import json
import shutil

import numpy as np
import pandas as pd
import pytest

from ghvppc.campaign.cases import FixedGainCase
from ghvppc.campaign.dispersions import load_dispersions
from ghvppc.campaign.executors import SerialExecutor
from ghvppc.campaign.runner import CampaignSpec, run_campaign
from ghvppc.campaign.storage import (
    CampaignError,
    CampaignStore,
    campaign_identity,
    open_series,
    read_runs,
)
from ghvppc.campaign.worker import SeriesSpec

MASS = {
    "name": "mass",
    "parameter": [
        {"name": "mass", "key": "plant.uncertainty.mass.constant", "distribution": "uniform",
         "low": -0.2, "high": 0.2},
    ],
}  # fmt: skip
RUNS, BATCH = 6, 2  # three batches


def _spec(seed=11, runs=RUNS, duration=0.5, batch_size=BATCH):
    d = load_dispersions(MASS)
    case = FixedGainCase(dispersions=d, duration=duration, gains={"fixed": 1.0, "soft": 0.5})
    return CampaignSpec(case, ("fixed", "soft"), runs, seed, d, series=SeriesSpec(every=0.05),
                        batch_size=batch_size)  # fmt: skip


def _run(folder, spec, resume=False):
    return run_campaign(spec, folder, SerialExecutor(), resume=resume, plots=False)


@pytest.fixture(scope="module")
def clean(tmp_path_factory):
    """A finished clean campaign: (folder, table, series values)."""
    folder = tmp_path_factory.mktemp("clean") / "c"
    res = _run(folder, _spec())
    with open_series(folder) as ds:
        series = {v: ds[v].values.copy() for v in ds.data_vars}
    return folder, res.table, series


@pytest.fixture
def copy(clean, tmp_path):
    """A fresh copy of the clean campaign folder."""
    folder = tmp_path / "c"
    shutil.copytree(clean[0], folder)
    (folder / "runs.parquet").unlink()
    return folder


def _assert_clean(folder, clean, res):
    pd.testing.assert_frame_equal(clean[1], res.table, check_exact=True)
    pd.testing.assert_frame_equal(clean[1], read_runs(folder), check_exact=True)
    with open_series(folder) as ds:
        assert set(ds.data_vars) == set(clean[2])
        for v, ref in clean[2].items():
            np.testing.assert_array_equal(ds[v].values, ref)


@pytest.mark.parametrize("change", [{"seed": 8}, {"runs": 4, "duration": 0.4}, {}])
def test_a_folder_with_parts_but_no_manifest_is_refused(copy, change):
    (copy / "manifest.json").unlink()
    for resume in (False, True):
        with pytest.raises(CampaignError, match="no manifest.json") as err:
            _run(copy, _spec(**change), resume=resume)
        assert "\n" not in str(err.value)
    assert sorted(p.name for p in (copy / "parts").iterdir()) == [
        "part-00000.parquet", "part-00001.parquet", "part-00002.parquet"
    ]  # fmt: skip


def test_a_part_copied_over_another_batch_is_recomputed(copy, clean):
    store = CampaignStore(copy)
    shutil.copyfile(store.part_path(0), store.part_path(2))
    res = _run(copy, _spec(), resume=True)
    assert res.simulated == BATCH
    assert [why for _, why in res.rejected] == ["it is batch 0's file"] * 2  # part and series
    _assert_clean(copy, clean, res)


def test_a_stray_extra_part_is_set_aside_not_counted(copy, clean):
    store = CampaignStore(copy)
    shutil.copyfile(store.part_path(1), store.part_path(7))
    shutil.copyfile(store.series_path(1), store.series_path(7))
    (copy / "parts" / "part-1.parquet").write_bytes(store.part_path(1).read_bytes())
    res = _run(copy, _spec(), resume=True)
    assert res.simulated == 0
    assert len(res.rejected) == 3 and len(res.table) == RUNS * 2
    assert len(list((copy / "rejected").iterdir())) == 3  # moved, never deleted
    _assert_clean(copy, clean, res)


@pytest.mark.parametrize("what", ["truncate", "delete", "garbage"])
@pytest.mark.parametrize("kind", ["series", "part"])
def test_a_damaged_or_missing_file_is_recomputed(copy, clean, what, kind):
    store = CampaignStore(copy)
    path = store.series_path(1) if kind == "series" else store.part_path(1)
    if what == "truncate":
        data = path.read_bytes()
        path.write_bytes(data[: len(data) // 2])
    elif what == "delete":
        path.unlink()
    else:
        path.write_bytes(b"\x00not a file of ours" * 50)
    res = _run(copy, _spec(), resume=True)
    assert res.simulated == BATCH
    _assert_clean(copy, clean, res)


def test_another_campaigns_part_is_recomputed(tmp_path, copy, clean):
    other = _run(tmp_path / "other", _spec(seed=8))
    store = CampaignStore(copy)
    shutil.copyfile(CampaignStore(other.path).part_path(1), store.part_path(1))
    shutil.copyfile(CampaignStore(other.path).series_path(1), store.series_path(1))
    res = _run(copy, _spec(), resume=True)
    assert res.simulated == BATCH
    assert {why for _, why in res.rejected} == {"another campaign's file", "series: missing"} or {
        why for _, why in res.rejected
    } == {"another campaign's file"}
    _assert_clean(copy, clean, res)


def test_an_edited_part_fails_its_checksum(copy, clean):
    import pyarrow.parquet as pq

    store = CampaignStore(copy)
    path = store.part_path(0)
    t = pq.read_table(path)
    df = t.to_pandas()
    df.loc[0, "alpha.iae"] = 123.0
    import pyarrow as pa

    edited = pa.Table.from_pandas(df, preserve_index=False).replace_schema_metadata(
        t.schema.metadata
    )
    pq.write_table(edited, path)
    res = _run(copy, _spec(), resume=True)
    assert [why for _, why in res.rejected][0] == "checksum mismatch"
    _assert_clean(copy, clean, res)


def test_files_carry_the_identity_of_their_campaign(clean):
    import pyarrow.parquet as pq

    folder = clean[0]
    manifest = json.loads((folder / "manifest.json").read_text())
    ident = campaign_identity(manifest)
    meta = json.loads(pq.read_schema(folder / "parts" / "part-00001.parquet").metadata[b"ghvppc"])
    assert meta["campaign"] == ident and meta["batch"] == 1 and meta["runs"] == [2, 4]
    assert meta["rows"] == 4 and len(meta["checksum"]) == 64


def test_read_runs_and_open_series_refuse_foreign_files(copy):
    store = CampaignStore(copy)
    shutil.copyfile(store.part_path(0), store.part_path(2))
    with pytest.raises(CampaignError, match="does not belong"):
        read_runs(copy)
    shutil.copyfile(store.series_path(0), store.series_path(2))
    with pytest.raises(CampaignError, match="does not belong"):
        open_series(copy)


def test_a_failed_start_leaves_no_folder(tmp_path):
    class Broken(SerialExecutor):
        def start(self):
            raise OSError(111, "Connection refused")

    spec = _spec()
    with pytest.raises(OSError):
        run_campaign(spec, tmp_path / "new", Broken(), plots=False)
    assert not (tmp_path / "new").exists()


def test_draws_are_lazy_and_huge_run_counts_are_refused_up_front(tmp_path, monkeypatch):
    import ghvppc.simulate.engine as engine
    from ghvppc.campaign.runner import check_folder
    from ghvppc.simulate.engine import MemoryLimitError

    # the run table of 10**9 runs x 2 controllers (~4.8 TB) against a pinned 16 GiB,
    # not against this machine's memory
    monkeypatch.setattr(engine, "available_memory", lambda: 16 * 2**30)
    with pytest.raises(MemoryLimitError, match=r"would need about .* of memory") as err:
        check_folder(_spec(runs=10**9, batch_size=64), tmp_path / "huge", False)
    assert "1000000000 runs" in str(err.value) and "\n" not in str(err.value)
    assert not (tmp_path / "huge").exists()


class _NeverReady:
    """A preload thread that never finishes (its callbacks never run): batches stay held."""

    def join(self, timeout=None):
        raise AssertionError("joined a preload that never finishes")


class _Done:
    """A preload thread that already finished (run synchronously by the fake preload)."""

    def join(self, timeout=None):
        return None


def _sync_preload(*work):
    for w in work:
        w()
    return _Done()


@pytest.mark.parametrize("warm", ["ready", "never"])
def test_draws_are_built_only_as_batches_are_dispatched(tmp_path, monkeypatch, warm):
    """A campaign of 50,000 runs, interrupted after two batches, drew only what it dispatched.

    The two finished batches are kept whether the write path's warm-up finished before
    them (written at once) or not (held, then written on the interrupt): the preload is
    replaced by one that finishes before the runs or never, so neither case depends on
    timing.
    """
    import ghvppc.campaign.runner as runner

    monkeypatch.setattr(runner, "preload", _sync_preload if warm == "ready"
                        else lambda *work: _NeverReady())  # fmt: skip
    calls = [0]
    real = runner.draw_run

    def counting(*args):
        calls[0] += 1
        return real(*args)

    monkeypatch.setattr(runner, "draw_run", counting)

    class TwoBatches(SerialExecutor):
        def imap_unordered(self, tasks, max_in_flight=None):
            assert not isinstance(tasks, list | tuple)  # a lazy iterable
            for i, item in enumerate(super().imap_unordered(tasks, max_in_flight)):
                yield item
                if i == 1:
                    raise KeyboardInterrupt

    spec = _spec(runs=50_000, batch_size=4)
    with pytest.raises(KeyboardInterrupt):
        run_campaign(spec, tmp_path / "big", TwoBatches(), plots=False)
    assert calls[0] <= 3 * 4  # the two finished batches and at most one more
    assert CampaignStore(tmp_path / "big").done_batches() == {0, 1}


@pytest.mark.parametrize("damage", ["copy-over", "stray", "truncate-series", "delete-series"])
def test_cli_resume_of_a_damaged_folder_gives_the_clean_table(tmp_path, capsys, damage):
    from ghvppc.cli.main import main

    argv = ["campaign", "paper-pitch-step", "--runs", "4", "-c", "pid", "--workers", "1",
            "--batch-size", "2", "--seed", "3", "--set", "duration=1", "--no-plots",
            "-q"]  # fmt: skip
    assert main([*argv, "--out", str(tmp_path / "clean")]) == 0
    assert main([*argv, "--out", str(tmp_path / "d")]) == 0
    store = CampaignStore(tmp_path / "d")
    if damage == "copy-over":
        shutil.copyfile(store.part_path(0), store.part_path(1))
    elif damage == "stray":
        shutil.copyfile(store.part_path(0), store.part_path(5))
    elif damage == "truncate-series":
        data = store.series_path(1).read_bytes()
        store.series_path(1).write_bytes(data[:100])
    else:
        store.series_path(0).unlink()
    capsys.readouterr()
    assert main([*argv, "--out", str(tmp_path / "d"), "--resume"]) == 0
    err = capsys.readouterr().err
    assert "did not belong to this campaign" in err
    pd.testing.assert_frame_equal(read_runs(tmp_path / "clean"), read_runs(tmp_path / "d"),
                                  check_exact=True)  # fmt: skip
