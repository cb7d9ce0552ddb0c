"""Golden closed-loop logs: seeded runs recorded once and compared with a stated tolerance.

The runs cover both plants, both paper controllers, the recommended preset and the sensor
noise.  Every logged column except the wall-clock ones (``solve_ms``, ``step_ms``,
``deadline_missed``) is compared:

* text, flag and integer columns (statuses, fix quality, end reasons) exactly, and so is where
  a float column is NaN; the one exception is the solver's ``iterations``, which may differ by
  one at a step: the Gauss-Newton stopping test (largest input change <= 1e-9 m/s) can flip on a
  rounding difference, and one more converged iteration moves a command by less than that;
* float columns within ``|now - golden| <= TOLERANCE * max(1, max|golden column|)``, i.e.
  1e-9 in SI units (1 nm, 1 nrad, 1 nm/s) for columns of magnitude up to 1 and 1e-9 relative to
  the column's largest value above that.

Why 1e-9: a new release of NumPy, SciPy or CasADi changes the last bits of some elementary
functions and summation orders.  Moving from the releases the logs were recorded with to numpy
2.4.6 / scipy 1.17.1 / casadi 3.8.2 changed the logs by at most 1.7e-12 (the dynamic plant's
ICR at step 0, 8e-13 of its magnitude) and no discrete column: the closed loop contracts such
differences instead of growing them.  1e-9 leaves 500x room above that, and stays 80x below
the smallest behaviour change tried: a weight changed by one part in a million moves a command
by 8e-8 m/s (tests/test_golden.py runs that and a limit and a step of delay, and a 1e-13
perturbation of the payload that must pass).

Developer tools (``python tests/golden.py --help``): ``--record`` regenerates the files after a
change that alters behaviour on purpose (say so in the commit message; a refactor must leave
them untouched); ``--exact`` compares bit for bit, which holds only in the environment the logs
were recorded in: ``requirements/lock.txt``.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Mapping
from pathlib import Path

import numpy as np

GOLDEN_DIR = Path(__file__).parent / "data" / "golden"
#: (file stem, scenario, variant, duration_s)
RUNS = (
    ("paper-sim_improved", "paper-sim", "improved", 20.0),
    ("paper-sim_conventional", "paper-sim", "conventional", 20.0),
    # the benign field scenario the recordings were first made on (now ``field-50kg-clean``)
    ("field-50kg_improved", "field-50kg-clean", "improved", 12.0),
    ("field-50kg_conventional", "field-50kg-clean", "conventional", 12.0),
    # the recommended preset (slip-aware horizon, EKF, lever arm, delay and offset integral) on
    # the field with RTK float episodes
    ("field-50kg-calibrated_adaptive", "field-50kg", "adaptive", 30.0),
    ("paper-sim_adaptive", "paper-sim", "adaptive", 20.0),
)
#: Wall-clock columns: they differ from run to run.
TIMING_COLUMNS = ("solve_ms", "step_ms", "deadline_missed")
#: Float tolerance in SI units, relative above magnitude 1 (module docstring).
TOLERANCE = 1e-9
#: Integer columns allowed to differ by one at a step (module docstring).
ITERATION_COLUMNS = ("iterations",)


def record(
    scenario: str,
    variant: str,
    duration_s: float,
    overrides: Mapping[str, object] | None = None,
) -> dict[str, np.ndarray]:
    """The comparable columns of one seeded run (numbers as they are, strings as str).

    The controller runs on a fake clock, so that no step can miss its deadline on a loaded
    machine (a missed deadline changes the status and the command of that step).
    """
    from fakeclock import FakeClock
    from trackmpc.scenario.run import run

    log = run(scenario, variant, duration_s=duration_s, overrides=overrides, clock=FakeClock()).log
    out = {}
    for name, values in log.columns.items():
        if name in TIMING_COLUMNS:
            continue
        out[name] = values.astype(str) if values.dtype == object else values
    return out


def differences(
    now: Mapping[str, np.ndarray], golden: Mapping[str, np.ndarray], *, exact: bool = False
) -> list[str]:
    """The columns of ``now`` that differ from ``golden`` beyond the tolerance, described.

    ``now`` may be shorter than ``golden`` (a shorter run of the same scenario is a prefix of
    the recorded one); it is compared with the golden run's first rows.  ``exact`` compares
    every column bit for bit.
    """
    found = []
    missing = sorted(set(golden) ^ set(now))
    if missing:
        found.append(f"columns only in one log: {missing}")
    for name in sorted(set(golden) & set(now)):
        a = np.asarray(now[name])
        b = np.asarray(golden[name])[: len(a)]
        if a.shape != b.shape:
            found.append(f"{name}: shape {a.shape} != {b.shape}")
            continue
        if exact or a.dtype.kind not in "fc":
            if name in ITERATION_COLUMNS and not exact:
                worst = int(np.max(np.abs(a.astype(np.int64) - b.astype(np.int64)), initial=0))
                if worst > 1:
                    found.append(f"{name}: differs by {worst} at a step (allowed: 1)")
                continue
            equal_nan = a.dtype.kind in "fc"
            if not np.array_equal(a, b, equal_nan=equal_nan):
                first = int(np.flatnonzero(~_equal(a, b))[0])
                found.append(f"{name}: differs from row {first}")
            continue
        nan_a, nan_b = np.isnan(a), np.isnan(b)
        if np.any(nan_a != nan_b):
            found.append(
                f"{name}: NaN at other rows (first {int(np.flatnonzero(nan_a != nan_b)[0])})"
            )
            continue
        finite = ~nan_b
        if not finite.any():
            continue
        deviation = np.abs(a[finite] - b[finite])
        allowed = TOLERANCE * max(1.0, float(np.max(np.abs(b[finite]))))
        worst = float(np.max(deviation))
        if not worst <= allowed:  # also catches an infinity on one side only
            found.append(f"{name}: |difference| {worst:.3g} > {allowed:.3g}")
    return found


def _equal(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Element-wise equality, NaN equal to NaN."""
    same = a == b
    if a.dtype.kind in "fc":
        same |= np.isnan(a) & np.isnan(b)
    return np.asarray(same)


def load(stem: str) -> dict[str, np.ndarray]:
    """One recorded golden run."""
    with np.load(GOLDEN_DIR / f"{stem}.npz") as data:
        return {name: data[name] for name in data.files}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    mode = parser.add_mutually_exclusive_group(required=True)
    mode.add_argument("--record", action="store_true", help="write the golden files anew")
    mode.add_argument(
        "--exact",
        action="store_true",
        help="compare bit for bit (holds in the locked environment, requirements/lock.txt)",
    )
    args = parser.parse_args(argv)
    GOLDEN_DIR.mkdir(parents=True, exist_ok=True)
    failed = 0
    for stem, scenario, variant, duration in RUNS:
        now = record(scenario, variant, duration)
        if args.record:
            np.savez_compressed(GOLDEN_DIR / f"{stem}.npz", **now)
            print(f"wrote {stem}")
            continue
        found = differences(now, load(stem), exact=True)
        failed += bool(found)
        print(f"{stem}: {'bit-identical' if not found else '; '.join(found)}")
    return 1 if failed else 0


if __name__ == "__main__":
    sys.path.insert(0, str(Path(__file__).parent))  # fakeclock
    sys.exit(main())
