"""Golden set: every packaged scenario x each of its controllers, recorded bit for bit.

For every run ``ghvppc reproduce`` makes (each packaged scenario, each controller the
scenario lists, each shock amplitude of a sweep, and the nominal-plant run of a reentry
scenario) this records the termination, the number of samples, the final recorded state
(all 18 components) and every metric of the run (``reproduce.jobs.job_metrics``: the
metrics package's keys, the post-shock window and the claim extras).  Floats are stored
exactly as ``float.hex`` strings; ints, strings and ``None`` as themselves.

``tests/validation/test_golden.py`` re-runs every entry and requires the same values
bit for bit on a machine like the one that recorded them (same target CPU and
features, numba, llvmlite and C library: :func:`machine`, stored in the file); on
another machine, within the cross-machine round-off bound (:data:`CROSS_REL`: the
generated aero kernels let LLVM fuse and reassociate for the host CPU).  Whoever
changes results *on purpose* regenerates the file in the same commit and says why in
the commit message::

    python tools/golden.py            # rewrite tests/validation/golden/golden.json
    python tools/golden.py --check    # compare only, print every difference, exit 1 if any
    python tools/golden.py --bound    # compare only, print the size of the differences

``--bound`` is the number a round-off-level change quotes: the largest relative
difference ``|a - b| / max(|a|, |b|)`` of the final states and of the metrics over all
runs, counting only values above ``--floor`` in magnitude (below it a value is itself
round-off, e.g. a 1e-17 rad error of an untouched channel, and its absolute difference
is reported instead), and whether any run's termination or sample count changed.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
import tempfile
from collections.abc import Iterator, Mapping
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]
GOLDEN = ROOT / "tests" / "validation" / "golden" / "golden.json"
FORMAT = 2


#: cross-machine comparison (a golden file recorded on another CPU): a number may move
#: by ``CROSS_REL * max(|a|, |b|) + CROSS_ABS``.  Why a tolerance at all: numba
#: compiles for the host CPU, and the generated aero kernels allow FMA contraction and
#: reassociation (``fastmath`` contract/reassoc, never NaN-changing flags), so another
#: CPU (other vector width, other fusion choices) rounds a few operations differently
#: and the closed loop carries those ulps along.  Measured between two CPUs (session-3
#: machine vs AMD EPYC znver3, 41 runs): relative 9.5e-12 (final states) and 1.6e-11
#: (metrics) for values above 1e-9; absolute 6.6e-17 and 1.9e-15 below.  The absolute
#: part covers the metrics that are themselves small differences (a steady-state error
#: of 1e-8 rad carries the round-off of 0.1 rad signals: re-ordering the aero sums
#: moved one by 1.4e-13): docs/reliability.md.  A change of the model moves results by
#: far more.
CROSS_REL = 1e-9
CROSS_ABS = 1e-12


def machine() -> dict[str, str]:
    """What compiled round-off depends on besides the source: the target CPU numba
    compiles for (its name and a digest of its features), numba, llvmlite, the C library."""
    import hashlib
    import platform

    import llvmlite
    import llvmlite.binding as ll
    import numba

    cpu = numba.config.CPU_NAME or ll.get_host_cpu_name()
    feats = numba.config.CPU_FEATURES or ll.get_host_cpu_features().flatten()
    return {
        "cpu": str(cpu),
        "features": hashlib.sha256(str(feats).encode()).hexdigest()[:16],
        "numba": numba.__version__,
        "llvmlite": llvmlite.__version__,
        "libc": "-".join(platform.libc_ver()),
    }


def same_machine(doc: Mapping[str, Any]) -> bool:
    """Whether the golden document ``doc`` was recorded on a machine like this one."""
    return bool(doc.get("machine") == machine())


def within_cross_machine(expected: Mapping[str, Any], actual: Mapping[str, Any]) -> list[str]:
    """Differences beyond the cross-machine round-off bound (empty when within it).

    Termination, sample count and times exact; non-finite and non-numeric values
    exact; numbers within ``CROSS_REL * max(|a|, |b|) + CROSS_ABS``.
    """
    diffs: list[str] = []
    for k in ("termination", "termination_time", "n_samples", "final_time"):
        if expected[k] != actual[k]:
            diffs.append(f"{k}: recorded {expected[k]!r}, now {actual[k]!r}")

    def check(what: str, a: Any, b: Any) -> None:
        fa, fb = _num(a), _num(b)
        if fa is None or fb is None or not (math.isfinite(fa) and math.isfinite(fb)):
            if a != b:
                diffs.append(f"{what}: recorded {_show(a)}, now {_show(b)}")
            return
        tol = CROSS_REL * max(abs(fa), abs(fb)) + CROSS_ABS
        if abs(fa - fb) > tol:
            diffs.append(f"{what}: recorded {fa!r}, now {fb!r} (|difference| "
                         f"{abs(fa - fb):.3g} > {tol:.3g})")  # fmt: skip

    for i, (a, b) in enumerate(zip(expected["final_state"], actual["final_state"], strict=True)):
        check(f"final_state[{i}]", a, b)
    em, am = expected["metrics"], actual["metrics"]
    for k, v in em.items():
        if k not in am:
            diffs.append(f"metric {k}: recorded {_show(v)}, no longer computed")
        else:
            check(f"metric {k}", v, am[k])
    return diffs


def encode(v: Any) -> Any:
    """A metric or state value as exact JSON data (floats as ``float.hex``)."""
    import numpy as np

    if isinstance(v, np.generic):
        v = v.item()
    if isinstance(v, bool) or v is None or isinstance(v, str | int):
        return v
    if isinstance(v, float):
        return float.hex(v) if math.isfinite(v) or math.isnan(v) else repr(v)
    raise TypeError(f"cannot encode {type(v).__name__}: {v!r}")


def key_of(rec: Mapping[str, Any]) -> str:
    """Readable unique key of one run: ``scenario/controller[/sweep][/variant]``."""
    parts = [rec["scenario"], rec["controller"]]
    if rec["sweep_value"] is not None:
        parts.append(f"{float(rec['sweep_value']):g}")
    if rec["variant"]:
        parts.append(rec["variant"])
    return "/".join(parts)


def jobs() -> list[Any]:
    """The reproduction plan over every packaged scenario (builds every run spec)."""
    from ghvppc.reproduce.jobs import plan
    from ghvppc.scenarios.registry import load_all

    return plan(load_all())


def record(job: Any) -> dict[str, Any]:
    """Run one job and return its golden record."""
    from ghvppc.reproduce.jobs import job_metrics
    from ghvppc.simulate.api import run_spec

    res = run_spec(job.spec)
    ds = res.to_xarray()
    metrics = job_metrics(ds, job.info)
    return {
        "scenario": job.scenario,
        "controller": job.controller,
        "sweep_value": job.sweep_value,
        "variant": job.variant,
        "termination": res.termination,
        "termination_time": encode(float(res.termination_time)),
        "n_samples": int(res.t.shape[0]),
        "final_time": encode(float(res.t[-1])),
        "final_state": [encode(float(v)) for v in res.x[-1]],
        "metrics": {k: encode(v) for k, v in sorted(metrics.items())},
    }


def iter_records() -> Iterator[dict[str, Any]]:
    """Every golden record of the current code, in plan order."""
    for job in jobs():
        yield record(job)


def compare(expected: Mapping[str, Any], actual: Mapping[str, Any]) -> list[str]:
    """Differences between two records (empty when bit-identical).

    Every recorded metric must be reproduced exactly; a metric the code computes but
    the file does not record yet (a newly added key) is not a difference.
    """
    diffs: list[str] = []
    for k in ("termination", "termination_time", "n_samples", "final_time"):
        if expected[k] != actual[k]:
            diffs.append(f"{k}: recorded {expected[k]!r}, now {actual[k]!r}")
    for i, (a, b) in enumerate(zip(expected["final_state"], actual["final_state"], strict=True)):
        if a != b:
            diffs.append(f"final_state[{i}]: recorded {_show(a)}, now {_show(b)}")
    em, am = expected["metrics"], actual["metrics"]
    for k, v in em.items():
        if k not in am:
            diffs.append(f"metric {k}: recorded {_show(v)}, no longer computed")
        elif am[k] != v:
            diffs.append(f"metric {k}: recorded {_show(v)}, now {_show(am[k])}")
    return diffs


def _num(v: Any) -> float | None:
    if isinstance(v, str) and v.startswith(("0x", "-0x")):
        return float.fromhex(v)
    if isinstance(v, float | int) and not isinstance(v, bool):
        return float(v)
    return None


def bound(recorded: Mapping[str, Any], now: Mapping[str, Any], floor: float) -> dict[str, Any]:
    """Size of the differences between two golden sets (see the module docstring)."""
    out: dict[str, Any] = {
        "runs": 0, "termination_changed": [], "state_rel": (0.0, ""), "state_abs_small": 0.0,
        "metric_rel": (0.0, ""), "metric_abs_small": (0.0, ""),
    }  # fmt: skip

    def rel(a: float, b: float) -> float:
        m = max(abs(a), abs(b))
        return 0.0 if m == 0.0 or a == b else abs(a - b) / m

    for k in sorted(set(recorded) & set(now)):
        e, a = recorded[k], now[k]
        out["runs"] += 1
        if any(e[f] != a[f] for f in ("termination", "termination_time", "n_samples")):
            out["termination_changed"].append(k)
            continue
        for i, (x, y) in enumerate(zip(e["final_state"], a["final_state"], strict=True)):
            fx, fy = _num(x), _num(y)
            if fx is None or fy is None or not (math.isfinite(fx) and math.isfinite(fy)):
                continue
            if max(abs(fx), abs(fy)) > floor:
                r = rel(fx, fy)
                if r > out["state_rel"][0]:
                    out["state_rel"] = (r, f"{k} final_state[{i}]")
            else:
                out["state_abs_small"] = max(out["state_abs_small"], abs(fx - fy))
        for m, v in e["metrics"].items():
            fx, fy = _num(v), _num(a["metrics"].get(m))
            if fx is None or fy is None or not (math.isfinite(fx) and math.isfinite(fy)):
                if v != a["metrics"].get(m):
                    out["termination_changed"].append(f"{k} metric {m}")
                continue
            if max(abs(fx), abs(fy)) > floor:
                r = rel(fx, fy)
                if r > out["metric_rel"][0]:
                    out["metric_rel"] = (r, f"{k} {m}")
            elif abs(fx - fy) > out["metric_abs_small"][0]:
                out["metric_abs_small"] = (abs(fx - fy), f"{k} {m}")
    return out


def _show(v: Any) -> str:
    if isinstance(v, str) and v.startswith(("0x", "-0x")):
        return f"{float.fromhex(v)!r} ({v})"
    return repr(v)


def load(path: Path = GOLDEN) -> dict[str, Any]:
    """The recorded golden set ``{"format", "runs": {key: record}}``."""
    doc = json.loads(path.read_text(encoding="utf-8"))
    if doc.get("format") != FORMAT:
        raise ValueError(f"{path}: golden format {doc.get('format')!r}, expected {FORMAT}")
    return doc


def dump(records: list[dict[str, Any]], path: Path = GOLDEN) -> None:
    """Write the golden set atomically, one run per line block (diff-friendly)."""
    runs = {key_of(r): r for r in records}
    lines = [
        "{",
        f' "format": {FORMAT},',
        ' "regenerate": "python tools/golden.py (say why in the commit message)",',
        f' "machine": {json.dumps(machine(), sort_keys=True)},',
        ' "runs": {',
    ]
    items = list(runs.items())
    for i, (k, r) in enumerate(items):
        sep = "," if i < len(items) - 1 else ""
        lines.append(f"  {json.dumps(k)}: {json.dumps(r, sort_keys=True)}{sep}")
    lines += [" }", "}", ""]
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=".golden-", suffix=".tmp")
    try:
        with os.fdopen(fd, "w", encoding="utf-8") as fh:
            fh.write("\n".join(lines))
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--check", action="store_true", help="compare with the file, do not write")
    ap.add_argument("--bound", action="store_true", help="print the size of the differences")
    ap.add_argument(
        "--floor",
        type=float,
        default=1e-9,
        help="magnitude below which a value "
        "counts as round-off (absolute difference reported; default %(default)g)",
    )
    ap.add_argument("--path", type=Path, default=GOLDEN, help="golden file (default: %(default)s)")
    args = ap.parse_args(argv)
    records = list(iter_records())
    if args.bound:
        b = bound(load(args.path)["runs"], {key_of(r): r for r in records}, args.floor)
        print(
            f"{b['runs']} runs compared; termination/sample count/non-finite metric changed: "
            f"{b['termination_changed'] or 'none'}"
        )
        print(
            f"final state, |value| > {args.floor:g}: max relative difference "
            f"{b['state_rel'][0]:.3g} ({b['state_rel'][1]}); below: max absolute "
            f"{b['state_abs_small']:.3g}"
        )
        print(
            f"metrics, |value| > {args.floor:g}: max relative difference "
            f"{b['metric_rel'][0]:.3g} ({b['metric_rel'][1]}); below: max absolute "
            f"{b['metric_abs_small'][0]:.3g} ({b['metric_abs_small'][1]})"
        )
        return 0
    if not args.check:
        dump(records, args.path)
        print(f"wrote {len(records)} runs to {args.path}")
        return 0
    doc = load(args.path)
    recorded = doc["runs"]
    now = {key_of(r): r for r in records}
    same = same_machine(doc)
    if not same:
        print(f"recorded on another machine ({doc.get('machine')}; this one {machine()}): "
              "comparing within the cross-machine round-off bound, not bit for bit")  # fmt: skip
    diff = compare if same else within_cross_machine
    bad = 0
    for k in sorted(set(recorded) | set(now)):
        if k not in now:
            print(f"{k}: recorded but no longer planned")
            bad += 1
        elif k not in recorded:
            print(f"{k}: planned but not recorded")
            bad += 1
        else:
            d = diff(recorded[k], now[k])
            for line in d:
                print(f"{k}: {line}")
            bad += bool(d)
    print(f"{len(now)} runs, {bad} differ")
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
