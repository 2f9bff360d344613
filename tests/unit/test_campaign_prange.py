"""The numba prange executor gives the same rows as the serial and process executors."""

from __future__ import annotations

import os
import sys

import numpy as np
import pandas as pd
import pytest

from ghvppc.campaign.cases import FixedGainCase
from ghvppc.campaign.dispersions import load_dispersions
from ghvppc.campaign.executors import SerialExecutor
from ghvppc.campaign.prange import PrangeExecutor, run_specs_parallel
from ghvppc.campaign.runner import CampaignSpec, run_campaign
from ghvppc.campaign.worker import SeriesSpec
from ghvppc.simulate.engine import run


def test_prange_results_equal_engine_run():
    d = load_dispersions("paper-reentry")
    case = FixedGainCase(dispersions=d, duration=0.5, gains={"fixed": 1.0, "soft": 0.5})
    specs = [case.build(c, {"mass": 0.1 * i, "Jx": 0.0, "Jy": -0.05 * i, "Jz": 0.0}, i)
             for i in range(3) for c in ("fixed", "soft")]  # fmt: skip
    for a, b in zip(run_specs_parallel(specs), (run(s) for s in specs), strict=True):
        assert a.termination == b.termination and a.termination_time == b.termination_time
        for f in ("t", "x", "cmd", "cmd_dot", "u", "diag", "flags", "mach", "qbar"):
            np.testing.assert_array_equal(getattr(a, f), getattr(b, f))


@pytest.mark.parametrize("chunk", [1, 3])  # 12 or 4 chunks through 3 rotating buffer sets
def test_prange_campaign_matches_serial(tmp_path, chunk):
    d = load_dispersions("paper-reentry")
    case = FixedGainCase(dispersions=d, duration=1.0, gains={"fixed": 1.0, "soft": 0.5},
                         faults={2: "raise", 3: "nan"})  # fmt: skip
    spec = CampaignSpec(case, ("fixed", "soft"), 6, 9, d, series=SeriesSpec(every=0.05),
                        batch_size=4)  # fmt: skip
    ref = run_campaign(spec, tmp_path / "s", SerialExecutor(), plots=False)
    got = run_campaign(spec, tmp_path / "p", PrangeExecutor(2, chunk=chunk), plots=False)
    pd.testing.assert_frame_equal(ref.table, got.table, check_exact=True)


def test_prange_executor_is_selectable():
    from ghvppc.campaign.executors import ProcessExecutor, make_executor

    assert isinstance(make_executor(2, kind="prange"), PrangeExecutor)
    assert isinstance(make_executor(2, kind="processes"), ProcessExecutor)
    assert isinstance(make_executor(1, kind="prange"), SerialExecutor)  # one worker: in-process


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="prctl is Linux only")
def test_summary_render_child_dies_with_its_parent(tmp_path):
    """The forked render child arms PR_SET_PDEATHSIG (reads it back with PR_GET_PDEATHSIG)."""
    import ctypes
    import signal

    from ghvppc.campaign.base import cpu_count
    from ghvppc.campaign.summary import render_concurrently

    if cpu_count() < 2:
        pytest.skip("one core: the jobs render in this process")

    def record(path):
        libc = ctypes.CDLL(None, use_errno=True)
        sig = ctypes.c_int(-1)
        libc.prctl(2, ctypes.byref(sig), 0, 0, 0)  # PR_GET_PDEATHSIG
        path.write_text(f"{os.getpid()} {sig.value}")
        return path

    a, b = tmp_path / "child.txt", tmp_path / "here.txt"
    assert render_concurrently([(a, record), (b, record)]) == [a, b]
    pid_child, sig_child = map(int, a.read_text().split())
    pid_here, sig_here = map(int, b.read_text().split())
    assert pid_here == os.getpid() and pid_child != pid_here  # the first job ran in a child
    assert sig_child == signal.SIGKILL
