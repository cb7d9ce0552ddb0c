"""Write tests/data/vehicle_log.csv: the example vehicle log of docs/using.md ("Bring your own
log"). A synthetic skid-steer whose slip is exactly Eq. 5 with an effective track width of 1.4
times its 0.68 m gauge (tests/eq5_plant.py, seed 11), 150 s at 10 Hz with RTK noise, in a
vehicle's own column names and without a heading column.

Run: ``python tests/data/make_vehicle_log.py``
"""

from __future__ import annotations

import csv
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent))

from eq5_plant import eq5_log  # noqa: E402
from trackmpc.estimation.validation import width_multiplier_k  # noqa: E402
from trackmpc.model.slip_map import SlipMap  # noqa: E402


def main() -> None:
    log = eq5_log(width_multiplier_k(1.4, SlipMap()), duration_s=150.0, seed=11)
    cols = ["meas_t_s", "meas_x_m", "meas_y_m", "meas_v_sl_mps", "meas_v_sr_mps"]
    with (HERE / "vehicle_log.csv").open("w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(["time", "east", "north", "left_track", "right_track", "gnss"])
        for i in range(len(log)):
            w.writerow([f"{float(log[c][i]):.6f}" for c in cols] + ["rtk_fixed"])


if __name__ == "__main__":
    main()
