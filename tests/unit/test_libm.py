"""ghvppc._libm: glibc's pow/exp cores give numba's ``**`` / ``math.exp`` numbers bit
for bit (edge cases included), the fallback binds numba's own functions, and a kernel
calling them loads from the disk cache in a fresh process (the symbols are registered
before it is linked)."""

from __future__ import annotations

import ctypes
import json
import math
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
from numba import njit

from ghvppc import _libm
from ghvppc._libm import libm_exp, libm_pow

_TINY = 5e-324  # smallest subnormal
_SUB = 2.2250738585072009e-308  # largest subnormal
_SPECIAL = [
    math.nan, -math.nan, math.inf, -math.inf, 0.0, -0.0, _TINY, -_TINY, _SUB, -_SUB,
    1.0, -1.0, 0.5, -0.5, 2.0, -2.0, 3.0, -3.0, 0.75, -7.5, 1e-300, 1e300, -1e300,
    1.0000000000000002, 0.9999999999999999, 709.78, 709.79, -745.13, -745.14, -708.4,
    1023.0, 1024.0, -1074.0, -1075.0, 2.0**52, 2.0**53 + 2.0, 1e20, -1e20,
]  # fmt: skip


def _arguments() -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Bases, exponents (every pair of specials, then seeded random pairs) and exp arguments."""
    s = np.array(_SPECIAL)
    bx, by = (a.ravel() for a in np.meshgrid(s, s))
    rng = np.random.default_rng(20261222)
    n = 40_000
    mag = np.exp(rng.uniform(-745.0, 709.0, n)) * rng.choice([-1.0, 1.0], n)
    ints = np.round(rng.uniform(-60.0, 60.0, n))  # negative bases need integer exponents
    expo = np.where(rng.random(n) < 0.5, ints, rng.uniform(-40.0, 40.0, n))
    base = np.where(rng.random(n) < 0.7, np.abs(mag) ** 0.01, mag)
    x = np.concatenate([bx, base, rng.uniform(0.5, 1.0, n)])
    y = np.concatenate([by, expo, rng.uniform(-35.0, 12.0, n)])  # US76: (T_b/T)^(g0/RL)
    e = np.concatenate([s, rng.uniform(-760.0, 720.0, n), -rng.uniform(0.69, 30.0, n)])
    return x, y, e


@njit
def _both_pow(x, y):
    ours = np.empty_like(x)
    numba_s = np.empty_like(x)
    for i in range(x.size):
        ours[i] = libm_pow(x[i], y[i])
        numba_s[i] = x[i] ** y[i]
    return ours, numba_s


@njit
def _both_exp(x):
    ours = np.empty_like(x)
    numba_s = np.empty_like(x)
    for i in range(x.size):
        ours[i] = libm_exp(x[i])
        numba_s[i] = math.exp(x[i])
    return ours, numba_s


def _bits(a: np.ndarray) -> np.ndarray:
    return np.ascontiguousarray(a).view(np.int64)


def _python(fn, *args: float) -> float | None:
    try:
        return float(fn(*args))
    except (ValueError, OverflowError):
        return None  # math raises where the C function returns NaN or +-inf


def test_pow_is_numbas_pow_bit_for_bit() -> None:
    x, y, _ = _arguments()
    ours, theirs = _both_pow(x, y)
    assert np.array_equal(_bits(ours), _bits(theirs))
    # the specials reach every branch: NaN, +-inf, +-0, subnormal results, ...
    assert np.isnan(ours).any() and np.isinf(ours).any() and (ours == 0.0).any()
    assert (np.signbit(ours) & (ours == 0.0)).any() and ((ours != 0) & (abs(ours) < _SUB)).any()
    for i in range(0, x.size, 7):
        want = _python(math.pow, x[i], y[i])
        if want is not None:
            assert want.hex() == float(ours[i]).hex(), (x[i], y[i])


def test_exp_is_numbas_exp_bit_for_bit() -> None:
    _, _, e = _arguments()
    ours, theirs = _both_exp(e)
    assert np.array_equal(_bits(ours), _bits(theirs))
    assert np.isinf(ours).any() and (ours == 0.0).any() and ((ours != 0) & (ours < _SUB)).any()
    for i in range(0, e.size, 7):
        want = _python(math.exp, e[i])
        if want is not None:
            assert want.hex() == float(ours[i]).hex(), e[i]


def test_python_side_is_math() -> None:
    assert libm_pow(0.875, -5.25).hex() == math.pow(0.875, -5.25).hex()
    assert libm_exp(-3.5).hex() == math.exp(-3.5).hex()


def _numba_address(name: str) -> int:
    from numba import _helperlib

    return int(_helperlib.c_helpers[name])


def test_fallback_binds_numbas_functions() -> None:
    want = {"ghvppc_pow": (_numba_address("pow"), "numba"),
            "ghvppc_exp": (_numba_address("exp"), "numba")}  # fmt: skip
    assert _libm.resolve("libghvppc-no-such-library.so.1") == want
    assert _libm.resolve("libc.so.6") == want  # loads, but has no such symbols
    # a symbol that is some other function fails the check
    assert not _libm._checked(_numba_address("exp"), 1, math.sin)


def test_fallback_gives_the_same_numbers() -> None:
    """The core and numba's function at their addresses, called through ctypes."""
    found = _libm.resolve()
    x, y, e = _arguments()
    two = ctypes.CFUNCTYPE(ctypes.c_double, ctypes.c_double, ctypes.c_double)
    one = ctypes.CFUNCTYPE(ctypes.c_double, ctypes.c_double)
    core_pow, numba_pow = two(found["ghvppc_pow"][0]), two(_numba_address("pow"))
    core_exp, numba_exp = one(found["ghvppc_exp"][0]), one(_numba_address("exp"))
    for i in range(0, x.size, 5):
        assert core_pow(x[i], y[i]).hex() == numba_pow(x[i], y[i]).hex()
    for i in range(0, e.size, 5):
        assert core_exp(e[i]).hex() == numba_exp(e[i]).hex()


def test_errno_as_numbas() -> None:
    """errno after overflow, underflow, a pole and a domain error: the same as numba's
    function sets (ERANGE, EDOM), and untouched on an ordinary argument."""
    found = _libm.resolve()
    two = ctypes.CFUNCTYPE(ctypes.c_double, ctypes.c_double, ctypes.c_double, use_errno=True)
    one = ctypes.CFUNCTYPE(ctypes.c_double, ctypes.c_double, use_errno=True)
    pairs = (
        (two(found["ghvppc_pow"][0]), two(_numba_address("pow")),
         [(10.0, 400.0), (10.0, -400.0), (0.0, -1.0), (-2.0, 0.5), (0.9, -3.3)]),
        (one(found["ghvppc_exp"][0]), one(_numba_address("exp")), [(800.0,), (-800.0,), (-2.5,)]),
    )  # fmt: skip
    for ours, theirs, cases in pairs:
        for args in cases:
            got = []
            for fn in (ours, theirs):
                ctypes.set_errno(0)
                value = fn(*args)
                got.append((value.hex(), ctypes.get_errno()))
            assert got[0] == got[1], args
    ctypes.set_errno(0)
    assert two(found["ghvppc_pow"][0])(0.9, -3.3) > 0.0 and ctypes.get_errno() == 0


def test_what_is_found_is_what_is_bound() -> None:
    """Where the cores are found (glibc: the CI and the developers' machines) they are
    what the kernels call, at addresses other than numba's."""
    found = _libm.resolve()
    assert _libm.BOUND == {k: v[1] for k, v in found.items()}
    if found["ghvppc_pow"][1] == "libm":
        assert found["ghvppc_pow"][0] != _numba_address("pow")
        assert found["ghvppc_exp"][0] != _numba_address("exp")


_CODE = """
import json
from ghvppc.atmosphere.us76 import atmosphere_scalar
out = [atmosphere_scalar(h) for h in (0.0, 15000.0, 30000.0, 60000.0, 90000.0)]
print(json.dumps({"out": [[v.hex() for v in o] for o in out],
                  "hits": sum(atmosphere_scalar.stats.cache_hits.values()),
                  "misses": sum(atmosphere_scalar.stats.cache_misses.values())}))
"""


def test_kernel_calling_the_cores_loads_from_the_disk_cache(tmp_path: Path) -> None:
    """Cold (compiles and caches), then a fresh process loading the cached machine code,
    which refers to ``ghvppc_pow``/``ghvppc_exp``: same bits as this process."""
    from ghvppc.atmosphere.us76 import atmosphere_scalar

    env = {k: v for k, v in os.environ.items() if k != "NUMBA_CACHE_DIR"}
    env["GHVPPC_CACHE_DIR"] = str(tmp_path / "ghv")
    runs = []
    for _ in range(2):
        out = subprocess.run(
            [sys.executable, "-c", _CODE], capture_output=True, text=True, check=True, env=env
        ).stdout
        runs.append(json.loads(out.strip().splitlines()[-1]))
    cold, cached = runs
    assert cold["misses"] == 1 and cold["hits"] == 0
    assert cached["hits"] == 1 and cached["misses"] == 0
    here = [
        [v.hex() for v in atmosphere_scalar(h)] for h in (0.0, 15000.0, 30000.0, 60000.0, 90000.0)
    ]
    assert cold["out"] == cached["out"] == here
