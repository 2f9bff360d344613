"""The worker-thread executor gives the rows of every other executor, whatever its worker count."""

from __future__ import annotations

import threading

import pandas as pd
import pytest

from ghvppc.campaign.cases import FixedGainCase
from ghvppc.campaign.dispersions import load_dispersions
from ghvppc.campaign.executors import ProcessExecutor, SerialExecutor, make_executor
from ghvppc.campaign.prange import PrangeExecutor
from ghvppc.campaign.runner import CampaignSpec, run_campaign
from ghvppc.campaign.storage import CampaignStore, open_series
from ghvppc.campaign.threads import ThreadExecutor
from ghvppc.campaign.worker import BatchOutput, BatchTask, SeriesSpec


def _spec(runs: int = 7, batch_size: int = 3, **case_kw: object) -> CampaignSpec:
    d = load_dispersions("paper-reentry")
    case_kw.setdefault("faults", {2: "raise", 3: "nan"})
    case = FixedGainCase(dispersions=d, duration=1.0, gains={"fixed": 1.0, "soft": 0.5},
                         **case_kw)  # type: ignore[arg-type]  # fmt: skip
    return CampaignSpec(case, ("fixed", "soft"), runs, 9, d, series=SeriesSpec(every=0.05),
                        batch_size=batch_size)  # fmt: skip


def _series(path):
    ds = open_series(path)
    try:
        return {v: ds[v].values.copy() for v in ds.data_vars}
    finally:
        ds.close()


def test_threads_campaign_equals_serial_prange_and_processes(tmp_path):
    """Same table and series files as the other executors (a raising and a NaN run included)."""
    spec = _spec()
    ref = run_campaign(spec, tmp_path / "s", SerialExecutor(), plots=False)
    assert (ref.table["termination"] == "error").sum() == 2  # run 2, both controllers
    assert (ref.table["termination"] == "nonfinite_control").sum() == 2  # run 3
    ref_series = _series(ref.path)
    for name, ex in [("t", ThreadExecutor(2)), ("p", PrangeExecutor(2)),
                     ("q", ProcessExecutor(2))]:  # fmt: skip
        got = run_campaign(spec, tmp_path / name, ex, plots=False)
        pd.testing.assert_frame_equal(ref.table, got.table, check_exact=True)
        for v, a in _series(got.path).items():
            pd.testing.assert_frame_equal(pd.DataFrame(a.reshape(a.shape[0], -1)),
                                          pd.DataFrame(ref_series[v].reshape(a.shape[0], -1)),
                                          check_exact=True)  # fmt: skip


@pytest.mark.parametrize("workers", [1, 3, 5])
def test_threads_results_do_not_depend_on_the_worker_count(tmp_path, workers):
    """1, 3 or 5 threads (more than runs per batch, more than cores) give the 2-thread table."""
    spec = _spec(runs=8, batch_size=2)
    ref = run_campaign(spec, tmp_path / "two", ThreadExecutor(2), plots=False)
    got = run_campaign(spec, tmp_path / "n", ThreadExecutor(workers), plots=False)
    pd.testing.assert_frame_equal(ref.table, got.table, check_exact=True)


def test_threads_in_flight_batches_are_bounded_and_yielded_complete():
    spec = _spec(runs=6, batch_size=1, faults={})
    tasks = [BatchTask(b, (b,), ({"mass": 0.0, "Jx": 0.0, "Jy": 0.0, "Jz": 0.0},), spec.case,
                       spec.controllers) for b in range(6)]  # fmt: skip
    pulled: list[int] = []

    def lazy():
        for t in tasks:
            pulled.append(t.batch)
            yield t

    ex = ThreadExecutor(2)
    try:
        got = []
        for task, out in ex.imap_unordered(lazy(), max_in_flight=1):
            assert isinstance(out, BatchOutput) and len(out.rows) == 2
            assert pulled == list(range(task.batch + 1))  # one batch in flight at a time
            got.append(task.batch)
        assert got == list(range(6))
    finally:
        ex.close()


def test_threads_a_bug_outside_a_run_loses_the_batch_not_the_campaign(monkeypatch):
    """An exception outside the per-run handling is the batch's outcome (no hang)."""
    import ghvppc.campaign.threads as threads

    def broken(*args, **kwargs):
        raise RuntimeError("bug")

    monkeypatch.setattr(threads, "run_one", broken)
    spec = _spec(runs=2, batch_size=1, faults={})
    task = BatchTask(0, (0, 1), ({"mass": 0.0}, {"mass": 0.1}), spec.case, spec.controllers)
    ex = ThreadExecutor(2)
    try:
        (outcome,) = list(ex.imap_unordered([task]))
    finally:
        ex.close()
    assert outcome[0] is task and isinstance(outcome[1], RuntimeError)


def test_threads_interrupt_stops_the_workers_and_keeps_finished_batches(tmp_path):
    """KeyboardInterrupt in the calling thread: finished batches are kept, no worker survives."""

    yielded: list[int] = []

    class Interrupted(ThreadExecutor):
        def imap_unordered(self, tasks, max_in_flight=None):
            for i, item in enumerate(super().imap_unordered(tasks, max_in_flight)):
                yielded.append(item[0].batch)
                yield item
                if i == 1:
                    raise KeyboardInterrupt

    spec = _spec(runs=40, batch_size=1, faults={})
    ex = Interrupted(2)
    with pytest.raises(KeyboardInterrupt):
        run_campaign(spec, tmp_path / "i", ex, plots=False)
    assert not [t for t in threading.enumerate() if t.name.startswith("ghvppc-run-")]
    # what is on disk is what was yielded (or less: writes held for the write path's
    # warm-up are lost to an interrupt, docs/campaign.md)
    assert len(yielded) == 2
    assert CampaignStore(tmp_path / "i").done_batches() <= set(yielded)
    res = run_campaign(spec, tmp_path / "i", ThreadExecutor(2), resume=True, plots=False)
    ref = run_campaign(spec, tmp_path / "r", SerialExecutor(), plots=False)
    pd.testing.assert_frame_equal(ref.table, res.table, check_exact=True)


def test_default_local_executor_is_threads_unless_a_controller_is_python():
    assert isinstance(make_executor(2), ThreadExecutor)
    assert isinstance(make_executor(2, kind="threads"), ThreadExecutor)
    assert isinstance(make_executor(2, compiled=False), ProcessExecutor)
    assert isinstance(make_executor(2, kind="prange"), PrangeExecutor)
    assert isinstance(make_executor(1), SerialExecutor)


def test_short_switch_interval_restores_on_exit_error_and_generator_close() -> None:
    """The GIL switch interval is lowered inside the block and restored however it ends."""
    import sys

    from ghvppc.campaign.base import short_switch_interval

    before = sys.getswitchinterval()
    with short_switch_interval(before / 4):
        assert sys.getswitchinterval() == pytest.approx(before / 4)  # stored as microseconds
    assert sys.getswitchinterval() == before
    with short_switch_interval(before * 4):  # never raised above the current interval
        assert sys.getswitchinterval() == before
    with pytest.raises(RuntimeError), short_switch_interval(before / 4):
        raise RuntimeError("boom")
    assert sys.getswitchinterval() == before

    def gen():
        with short_switch_interval(before / 4):
            yield sys.getswitchinterval()
            yield sys.getswitchinterval()

    g = gen()
    assert next(g) == pytest.approx(before / 4)
    g.close()  # an abandoned imap_unordered
    assert sys.getswitchinterval() == before
