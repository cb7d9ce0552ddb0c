"""Golden closed-loop logs: seeded runs recorded once, compared bit for bit by test_golden.py.

The runs cover both plants, both paper controllers and the sensor noise; every logged column
except the wall-clock ones (``solve_ms``, ``step_ms``, ``deadline_missed``) must reproduce
exactly.  A change that alters behaviour on purpose regenerates them with::

    python tests/golden.py

and says so in its commit message; a refactor must leave them untouched.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

GOLDEN_DIR = Path(__file__).parent / "data" / "golden"
#: (file stem, scenario, variant, duration_s)
RUNS = (
    ("paper-sim_improved", "paper-sim", "improved", 20.0),
    ("paper-sim_conventional", "paper-sim", "conventional", 20.0),
    # the benign field scenario the recordings were made on (now ``field-50kg-clean``)
    ("field-50kg_improved", "field-50kg-clean", "improved", 12.0),
    ("field-50kg_conventional", "field-50kg-clean", "conventional", 12.0),
    # the recommended preset (slip-aware horizon, EKF, lever arm, delay and offset integral) on
    # the calibrated field with RTK float; recorded with the code before its per-step fast paths
    ("field-50kg-calibrated_adaptive", "field-50kg", "adaptive", 30.0),
    ("paper-sim_adaptive", "paper-sim", "adaptive", 20.0),
)
#: Wall-clock columns: they differ from run to run.
TIMING_COLUMNS = ("solve_ms", "step_ms", "deadline_missed")
#: RunLog columns added after the recordings (the receiver's fix flag and sigma, issue 13):
#: test_golden checks their values on these noise-only runs instead of a recording.
ADDED_COLUMNS = ("meas_fix_quality", "meas_position_sigma_m")


def record(scenario: str, variant: str, duration_s: float) -> dict[str, np.ndarray]:
    """The comparable columns of one seeded run (numbers as float64, strings as str).

    The controller runs on a fake clock, so that no step can miss its deadline on a loaded
    machine (a missed deadline changes the status and the command of that step).
    """
    from fakeclock import FakeClock
    from trackmpc.run import run

    log = run(scenario, variant, duration_s=duration_s, clock=FakeClock()).log
    out = {}
    for name, values in log.columns.items():
        if name in TIMING_COLUMNS:
            continue
        out[name] = values.astype(str) if values.dtype == object else values
    return out


def main() -> int:
    GOLDEN_DIR.mkdir(parents=True, exist_ok=True)
    for stem, scenario, variant, duration in RUNS:
        np.savez_compressed(GOLDEN_DIR / f"{stem}.npz", **record(scenario, variant, duration))
        print(f"wrote {stem}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
