"""The numba prange executor gives the same rows as the serial and process executors."""

from __future__ import annotations

import numpy as np
import pandas as pd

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


def test_prange_campaign_matches_serial(tmp_path):
    d = load_dispersions("paper-reentry")
    case = FixedGainCase(dispersions=d, duration=1.0, gains={"fixed": 1.0, "soft": 0.5},
                         faults={2: "raise", 3: "nan"})  # fmt: skip
    spec = CampaignSpec(case, ("fixed", "soft"), 6, 9, d, series=SeriesSpec(every=0.05),
                        batch_size=4)  # fmt: skip
    ref = run_campaign(spec, tmp_path / "s", SerialExecutor(), plots=False)
    got = run_campaign(spec, tmp_path / "p", PrangeExecutor(2, chunk=3), plots=False)
    pd.testing.assert_frame_equal(ref.table, got.table, check_exact=True)


def test_default_local_executor_is_prange_unless_a_controller_is_python():
    from ghvppc.campaign.executors import ProcessExecutor, make_executor

    assert isinstance(make_executor(2), PrangeExecutor)
    assert isinstance(make_executor(2, compiled=False), ProcessExecutor)
    assert isinstance(make_executor(2, kind="processes"), ProcessExecutor)
    assert isinstance(make_executor(2, kind="prange"), PrangeExecutor)
    assert isinstance(make_executor(1), SerialExecutor)
