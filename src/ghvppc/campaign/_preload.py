"""Imported once by the process pool's fork server: load and warm the compiled kernels.

Every worker forked from the server then starts with the modules imported and
the numba kernels in memory, instead of paying ~1 s of imports and JIT-cache
loading on its first run.  Failures are ignored (a worker then simply warms up
on its first run).
"""

from __future__ import annotations

import contextlib


def warm() -> None:
    """Import the run path; execute a short run, its metrics, a trim and a linearisation."""
    import numpy as np

    import ghvppc.campaign.worker  # noqa: F401
    from ghvppc.simulate.engine import RunSpec, run
    from ghvppc.vehicle.params import PlantParams
    from ghvppc.vehicle.trim import trim

    plant = PlantParams.model_validate({})
    tr = trim(4590.0, 33000.0, 0.0, plant=plant)
    x0 = tr.state(4590.0, 33000.0, 0.0)
    spec = RunSpec(plant=plant, x0=x0, t_final=0.02, cmd_times=np.array([0.0]),
                   cmd_values=np.zeros((1, 3)))  # fmt: skip
    result = run(spec)
    with contextlib.suppress(Exception):
        import scipy.linalg  # noqa: F401

        from ghvppc.vehicle.linearize import jacobians

        jacobians(x0, plant)
    with contextlib.suppress(Exception):
        from ghvppc.metrics import compute_metrics

        compute_metrics(result)
    with contextlib.suppress(Exception):
        import ghvppc.scenarios.controllers  # noqa: F401
        import ghvppc.scenarios.loader  # noqa: F401
        import ghvppc.simulate.api  # noqa: F401
    with contextlib.suppress(Exception):
        import ghvppc.control.registry  # noqa: F401


with contextlib.suppress(Exception):
    # the fork server itself dies with the driver that started it
    from ghvppc._procs import set_parent_death_signal

    set_parent_death_signal()
with contextlib.suppress(Exception):
    warm()
