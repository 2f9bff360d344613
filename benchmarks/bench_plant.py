"""Plant-only and closed-loop run cost (prints figures; not a test).

Usage: ``python benchmarks/bench_plant.py [--repeat 7]``

* JIT compile time: measured in a subprocess with an empty numba cache.
* 100 s (20,000-step) plant run: RK4 at 0.005 s, ideal actuators, closed by this
  script's own fixed LQR state feedback (the open-loop vehicle diverges within
  seconds), after warm-up; best of ``--repeat``.
* Baseline: the same derivative evaluated as plain Python/NumPy (numba's
  ``NUMBA_DISABLE_JIT=1`` runs the very same source uncompiled) in a subprocess
  of the same run; per-derivative cost and the implied 20,000-step run time.
* Closed loop: the registered controllers (if present), same length.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time

# One BLAS thread: the LQR setup below calls LAPACK, and OpenBLAS's idle worker
# threads otherwise spin on this 2-core VM during the timed runs (perf showed
# blas_thread_server at 5-8 % of the samples).  Set before numpy is imported.
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import numpy as np  # noqa: E402


def _setup(variant: str = "faithful"):
    from scipy.linalg import solve_continuous_are

    from ghvppc.control.fixed import pack_fixed
    from ghvppc.vehicle.linearize import jacobians
    from ghvppc.vehicle.params import PlantParams
    from ghvppc.vehicle.trim import trim

    plant = PlantParams(aero_variant=variant)
    alpha0 = np.deg2rad(1.0)
    tr = trim(4590.0, 33000.0, alpha0, plant=plant)
    x0 = tr.state(4590.0, 33000.0, alpha0)
    A, B = jacobians(x0, plant)
    idx = [6, 7, 8, 9, 10, 11]  # alpha, beta, mu, p, q, r
    a = A[np.ix_(idx, idx)]
    b = B[idx, :]
    Q = np.diag([1 / np.deg2rad(0.5) ** 2, 1 / np.deg2rad(0.5) ** 2, 1 / np.deg2rad(1.0) ** 2,
                 1 / 0.2**2, 1 / 0.2**2, 1 / 0.2**2])  # fmt: skip
    R = np.eye(3) / np.deg2rad(5.0) ** 2
    S = solve_continuous_are(a, b, Q, R)
    K = np.linalg.solve(R, b.T @ S)
    CP = pack_fixed(tr.deflections, -K)
    return plant, x0, CP


def _spec(plant, x0, CP, t_final=100.0):
    from ghvppc.simulate.engine import RunSpec

    ct = np.array([0.0, 1.0])
    cv = np.zeros((2, 3))
    cv[:, 0] = x0[6]
    from ghvppc.control.builtin.fixed import FixedGain

    return RunSpec(plant=plant, x0=x0, t_final=t_final, cmd_times=ct, cmd_values=cv,
                   controller=FixedGain, controller_params=CP,
                   controller_state_size=1)  # fmt: skip


def _best(fn, repeat):
    ts = []
    for _ in range(repeat):
        t = time.perf_counter()
        fn()
        ts.append(time.perf_counter() - t)
    return min(ts)


def derivative_seconds(plant, x0, n_calls):
    """Best-of-3 seconds per compiled call of the plant derivative at ``x0`` (no control)."""
    from numba import njit

    from ghvppc.vehicle.eom import derivative, new_work

    P = plant.pack()
    D = plant.disturbance_table()
    pc = new_work()
    xd = np.empty(18)
    u = np.zeros(3)

    @njit
    def many(n, x, u, P, D, pc, xd):
        s = 0.0
        for _ in range(n):
            derivative(0.0, x, u, P, D, pc, xd)
            s += xd[10]
        return s

    many(10, x0, u, P, D, pc, xd)
    return _best(lambda: many(n_calls, x0, u, P, D, pc, xd), 3) / n_calls


def _child_compile() -> None:
    t = time.perf_counter()
    from ghvppc.simulate.engine import run

    plant, x0, CP = _setup()
    t_setup = time.perf_counter() - t
    t = time.perf_counter()
    res = run(_spec(plant, x0, CP, t_final=0.01))
    print(json.dumps({"compile_s": time.perf_counter() - t, "setup_s": t_setup,
                      "term": res.termination}))  # fmt: skip


def _child_python(n_calls: int) -> None:
    from ghvppc.vehicle.eom import derivative, new_work

    plant, x0, _CP = _setup()
    P = plant.pack()
    D = plant.disturbance_table()
    pc = new_work()
    xd = np.empty(18)
    u = np.zeros(3)
    t = time.perf_counter()
    for _ in range(n_calls):
        derivative(0.0, x0, u, P, D, pc, xd)
    dt = (time.perf_counter() - t) / n_calls
    print(json.dumps({"python_derivative_s": dt}))


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeat", type=int, default=7)
    ap.add_argument("--child", choices=["compile", "python"], default=None)
    args = ap.parse_args()
    if args.child == "compile":
        _child_compile()
        return
    if args.child == "python":
        _child_python(300)
        return

    env = dict(os.environ)
    with tempfile.TemporaryDirectory() as cache:
        env["NUMBA_CACHE_DIR"] = cache
        out = subprocess.run([sys.executable, __file__, "--child", "compile"], env=env,
                             capture_output=True, text=True, check=True).stdout  # fmt: skip
    cold = json.loads(out.strip().splitlines()[-1])
    env = dict(os.environ)
    env["NUMBA_DISABLE_JIT"] = "1"
    out = subprocess.run([sys.executable, __file__, "--child", "python"], env=env,
                         capture_output=True, text=True, check=True).stdout  # fmt: skip
    py = json.loads(out.strip().splitlines()[-1])

    from ghvppc.simulate.engine import run

    plant, x0, CP = _setup()
    spec = _spec(plant, x0, CP)
    t = time.perf_counter()
    res = run(spec)
    warm = time.perf_counter() - t
    plant_s = _best(lambda: run(spec), args.repeat)

    d_s = derivative_seconds(plant, x0, 200_000)

    steps = spec.n_steps
    print(
        f"plant run: {steps} steps ({spec.t_final:.0f} s simulated), termination={res.termination}"
    )
    print(f"  JIT compile (empty cache, whole loop): {cold['compile_s']:.1f} s")
    print(f"  first call in this process (cache load): {warm * 1e3:.1f} ms")
    print(f"  compiled run, best of {args.repeat}: {plant_s * 1e3:.2f} ms  "
          f"({spec.t_final / plant_s:,.0f} x real time; goal < 15 ms)")  # fmt: skip
    share = 4 * steps * d_s / plant_s
    print(f"  compiled derivative: {d_s * 1e9:.0f} ns/call; 4 x {steps} calls = "
          f"{4 * steps * d_s * 1e3:.1f} ms = {share:.0%} of the plant run "
          f"(the rest: loop, RK stages, controller, records)")  # fmt: skip
    print(f"  pure-Python/NumPy derivative (same source, NUMBA_DISABLE_JIT): "
          f"{py['python_derivative_s'] * 1e6:.0f} us/call")  # fmt: skip
    implied = py["python_derivative_s"] * 4 * steps
    print(f"  implied pure-Python 20,000-step RK4 run: {implied:.1f} s "
          f"-> compiled speed-up x{implied / plant_s:,.0f}")  # fmt: skip

    from ghvppc.control.registry import get_controller
    from ghvppc.simulate.engine import RunSpec

    print("closed loop, same 100 s hold at the trim (ratio to the plant-only run above):")
    for name in ("nppc", "ppc", "dsmc", "pid"):
        ctl = get_controller(name)
        cspec = RunSpec(
            plant=plant, x0=x0, t_final=spec.t_final, cmd_times=spec.cmd_times,
            cmd_values=spec.cmd_values, controller=ctl,
            controller_params=ctl().pack(), controller_state_size=ctl.state_size,
            is_ppc=ctl.is_ppc,
        )  # fmt: skip
        r = run(cspec)
        c_s = _best(lambda cspec=cspec: run(cspec), args.repeat)
        print(f"  {name:5s}: {c_s * 1e3:7.2f} ms = {c_s / plant_s:4.2f} x plant-only"
              f"  (termination={r.termination}; goal for nppc < 2 x)")  # fmt: skip


if __name__ == "__main__":
    main()
