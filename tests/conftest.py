"""Shared fixtures of the test suite: plants, trimmed states and a compiled RK driver.

The driver :func:`rk_run` advances the full 18-component state with
``ghvppc.simulate.loop.rk_step`` (the production step: the integrator of
``ghvppc.integrate.rk`` bound to the vehicle's derivative), holding the commanded
deflections ``u`` constant (zero-order hold, no controller) and recording the
state every ``every`` steps.  Tests get it through the :func:`integrate` fixture,
which accepts a tableau name and a :class:`~ghvppc.vehicle.params.PlantParams`.
"""

from __future__ import annotations

import hashlib
import math
import os
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, settings
from numba import njit

import ghvppc
from ghvppc.integrate.tableaus import get_tableau
from ghvppc.simulate.loop import rk_step
from ghvppc.vehicle.eom import N_WORK, actuator_sample, sample_point
from ghvppc.vehicle.layout import N_DCOL, N_STATE
from ghvppc.vehicle.params import PlantParams
from ghvppc.vehicle.trim import trim

# Hypothesis: the default profile is deterministic and keeps no example database, so a stale
# local .hypothesis/ folder cannot turn a clean clone red and every run tries the same
# examples.  It also measures no time: no deadline (hypothesis's default fails an example
# that takes over 200 ms, which a busy machine or a first numba compile reaches) and no
# too_slow health check (input generation timed by the wall clock).  Registering "ci"
# replaces hypothesis's own profile of that name (loaded when CI is set), so these are
# spelled out.  HYPOTHESIS_PROFILE=explore searches randomly (with the database).
settings.register_profile(
    "ci",
    derandomize=True,
    database=None,
    print_blob=True,
    deadline=None,
    suppress_health_check=[HealthCheck.too_slow],
)
settings.register_profile(
    "explore",
    derandomize=False,
    max_examples=500,
    deadline=None,
    suppress_health_check=[HealthCheck.too_slow],
)
settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "ci"))

#: The paper's initial flight condition (Sec. 4): V0 = 4590 m/s, h0 = 33 km.
V0 = 4590.0
H0 = 33000.0


def _drop_stale_rk_run_cache() -> None:
    """Delete the on-disk numba cache of :func:`rk_run` when its callees changed.

    numba's ``cache=True`` invalidates a cached function only when its *own* source
    file changes; ``rk_run`` inlines ``rk_step`` -> ``derivative`` -> aero, atmosphere
    kernels from other files, so an edit there would leave a stale ``rk_run``
    (silently integrating the old equations).  The cache is keyed here on the
    contents of every module of the package (and on its location), as ghvppc's own
    kernel cache is (``ghvppc._jitcache``); a hand-kept list of the sub-packages it
    depends on left out the top-level modules (``_jit``, whose inliner change applies
    to it, ``_borrow``, ``_layout``).
    """
    root = Path(ghvppc.__file__).resolve().parent
    digest = hashlib.sha256(str(root).encode())
    for src in sorted(root.rglob("*.py")):
        digest.update(str(src.relative_to(root)).encode() + src.read_bytes())
    cache = Path(__file__).resolve().parent / "__pycache__"
    stamp = cache / "conftest.rk_run.deps"
    key = digest.hexdigest()
    try:
        if stamp.read_text() == key:
            return
    except OSError:
        pass
    for f in cache.glob("conftest.rk_run-*.nb[ic]"):
        f.unlink(missing_ok=True)
    cache.mkdir(exist_ok=True)
    stamp.write_text(key)


_drop_stale_rk_run_cache()


@njit(cache=True)
def rk_run(x0, u, P, D, dt, n_steps, A, b, c, every, pin, sample):  # pragma: no cover - compiled
    """``n_steps`` RK steps of the whole state from ``x0`` (t0 = 0); samples every ``every``.

    With ``sample`` the actuator is sampled before every step exactly as the
    simulation loop does (``actuator_sample``: ideal-actuator rate/amplitude
    limits, clipping of servo deflections); without it the deflections of an
    ideal actuator stay at their initial values.

    ``pin`` (bool, length 18) marks components that are reset to their initial
    value before every step (used only by the torque-free test to keep the wind
    angles away from their singularities; see tests/validation/test_rigid_body.py).
    Returns an array of shape ``(n_steps // every + 1, 18)``.
    """
    n = x0.shape[0]
    x = x0.copy()
    xn = np.empty(n)
    K = np.empty((b.shape[0], n))
    xs = np.empty(n)
    pc = np.full(N_WORK, np.nan)
    out = np.empty((n_steps // every + 1, n))
    out[0, :] = x
    for k in range(n_steps):
        for i in range(n):
            if pin[i]:
                x[i] = x0[i]
        if sample:
            actuator_sample(x, u, P, dt)
        sample_point(x, pc)  # the loop's step reads the point of x (as run_loop writes it)
        rk_step(k * dt, x, u, P, D, dt, A, b, c, K, xs, pc, xn)
        for i in range(n):
            x[i] = xn[i]
        if (k + 1) % every == 0:
            out[(k + 1) // every, :] = x
    return out


def no_disturbance() -> np.ndarray:
    """An empty disturbance table (shape (0, 7))."""
    return np.zeros((0, N_DCOL))


def run_rk(
    x0: np.ndarray,
    plant: PlantParams | np.ndarray,
    dt: float,
    n_steps: int,
    *,
    method: str = "rk4",
    u: np.ndarray | None = None,
    D: np.ndarray | None = None,
    every: int = 1,
    pin: np.ndarray | None = None,
    sample: bool = False,
) -> np.ndarray:
    """Python front end of :func:`rk_run` (``u`` defaults to the initial deflections)."""
    tab = get_tableau(method)
    P = plant.pack() if isinstance(plant, PlantParams) else np.asarray(plant, dtype=np.float64)
    x0 = np.asarray(x0, dtype=np.float64)
    u = x0[12:15].copy() if u is None else np.asarray(u, dtype=np.float64)
    D = no_disturbance() if D is None else D
    pin = np.zeros(N_STATE, dtype=np.bool_) if pin is None else pin
    return rk_run(
        x0, u, P, D, float(dt), int(n_steps), tab.A, tab.b, tab.c, int(every), pin, bool(sample)
    )


def trimmed_state(
    variant: str = "faithful",
    alpha_deg: float = 1.0,
    velocity: float = V0,
    altitude: float = H0,
    plant: PlantParams | None = None,
) -> tuple[PlantParams, np.ndarray]:
    """Plant and moment-trimmed state (zero rates, beta = mu = gamma = 0)."""
    plant = plant or PlantParams(aero_variant=variant)
    alpha = math.radians(alpha_deg)
    tr = trim(velocity, altitude, alpha, plant=plant)
    return plant, tr.state(velocity, altitude, alpha)


@pytest.fixture
def plant() -> PlantParams:
    """The paper's vehicle with the faithful aero database (degrees inside the polynomials)."""
    return PlantParams()


@pytest.fixture
def plant_paper() -> PlantParams:
    """The paper's vehicle with the paper author's alpha scaling (5 * alpha[rad])."""
    return PlantParams(aero_variant="paper")


@pytest.fixture
def integrate() -> Callable[..., np.ndarray]:
    """The compiled fixed-step RK driver (see :func:`run_rk`)."""
    return run_rk


@pytest.fixture
def trimmed() -> Callable[..., tuple[PlantParams, np.ndarray]]:
    """Factory of moment-trimmed initial states (see :func:`trimmed_state`)."""
    return trimmed_state
