"""Grid search behind the baselines' default gains (issue 12).

Run:  python benchmarks/tune_baselines_grid.py [--controller NAME ...] [--workers 2] [--json]

Procedure (the same for every baseline, written in each config's docstring):

* scenario ``paper-sim`` at its full duration, with the noise seeds 101, 102 and 103 only --
  never the scenario's own seed (1), on which the comparison is reported;
* every combination of the grid below (the other fields at their defaults);
* score = mean over the seeds of ``lateral_cm.mean + longitudinal_cm.mean +
  100 * heading_rad.mean`` (cm + cm + cm per 0.01 rad); a run with a constraint violation, an
  end other than ``completed`` or a last status other than ``end_of_path`` disqualifies the
  combination;
* the lowest score wins; ties go to the earlier combination in grid order;
* rounds: where a round's best lay on the edge of its grid, the next round extends the grid
  beyond that edge (three rounds, four for MPPI; ``GRIDS`` holds them all, ``--resume``
  reuses an earlier run's results).

The grids are deliberately small (a handful of values per gain around the textbook choices);
the project's Optuna ``trackmpc tune`` re-tunes them later on a declared tune set, with the same
budget as the NMPC.
"""

from __future__ import annotations

import argparse
import itertools
import json
import math
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path
from typing import Any

SCENARIO = "paper-sim"
SEEDS = (101, 102, 103)

#: controller -> list of parameter grids (each a dict of field -> values; combined as a product).
GRIDS: dict[str, list[dict[str, list[Any]]]] = {
    "pure-pursuit": [
        {
            "lookahead": ["fixed"],
            "lookahead_m": [0.2, 0.3, 0.5, 0.8],
            "k_along_per_s": [0.3, 0.6, 1.0, 1.5],
        },
        {
            "lookahead": ["speed"],
            "lookahead_m": [0.2, 0.3, 0.5],
            "lookahead_time_s": [0.5, 1.0, 1.5],
            "k_along_per_s": [0.6, 1.0, 1.5],
        },
        # round 2: the best k_along lay on the edge
        {"lookahead": ["fixed"], "lookahead_m": [0.3, 0.5], "k_along_per_s": [2.0, 3.0]},
        {
            "lookahead": ["speed"],
            "lookahead_m": [0.2, 0.3],
            "lookahead_time_s": [1.0],
            "k_along_per_s": [2.0, 3.0],
        },
        # round 3: still on the edge
        {"lookahead": ["fixed"], "lookahead_m": [0.5], "k_along_per_s": [4.0, 6.0]},
        {
            "lookahead": ["speed"],
            "lookahead_m": [0.2],
            "lookahead_time_s": [1.0],
            "k_along_per_s": [4.0, 6.0],
        },
    ],
    "stanley": [
        {
            "k_heading_per_s": [1.0, 2.0, 3.0],
            "k_cross_per_s": [0.5, 1.0, 2.0, 4.0],
            "softening_speed_mps": [0.05, 0.2],
            "k_along_per_s": [0.6, 1.0, 1.5],
        },
        # round 2: the best k_heading and k_along lay on the edge
        {
            "k_heading_per_s": [3.0, 4.0, 5.0],
            "k_cross_per_s": [1.0],
            "softening_speed_mps": [0.05, 0.2],
            "k_along_per_s": [1.5, 2.0, 3.0],
        },
        # round 3: k_along still on the edge
        {
            "k_heading_per_s": [4.0, 5.0],
            "k_cross_per_s": [1.0],
            "softening_speed_mps": [0.2],
            "k_along_per_s": [4.0, 6.0],
        },
    ],
    "kanayama": [
        {
            "k_x_per_s": [0.5, 1.0, 2.0, 3.0],
            "k_y_per_m2": [4.0, 10.0, 25.0],
            "k_theta_per_m": [2.0, 4.0, 8.0],
        },
        # round 2: the best k_x and k_theta lay on the edge
        {"k_x_per_s": [3.0, 4.0, 6.0], "k_y_per_m2": [10.0, 25.0], "k_theta_per_m": [8.0, 12.0]},
        # round 3: k_theta still on the edge
        {"k_x_per_s": [3.0], "k_y_per_m2": [6.0, 10.0], "k_theta_per_m": [16.0, 24.0]},
    ],
    "mppi": [
        {
            "temperature": [0.3, 1.0, 3.0],
            "yaw_rate_noise_radps": [0.05, 0.1, 0.2],
            "path_weight": [400.0, 1000.0],
            "constraint_weight": [0.0, 1.0],
        },
        # round 2: the best yaw-rate noise lay on the edge
        {
            "temperature": [1.0, 2.0],
            "yaw_rate_noise_radps": [0.025, 0.05],
            "path_weight": [1000.0],
            "constraint_weight": [0.0],
        },
        # round 3: the best path weight lay on the edge
        {
            "temperature": [1.0, 2.0],
            "yaw_rate_noise_radps": [0.05],
            "path_weight": [2500.0],
            "constraint_weight": [0.0],
        },
        # round 4: then the best lay on the lower edge of the path weight
        {
            "temperature": [1.0],
            "yaw_rate_noise_radps": [0.1, 0.2],
            "path_weight": [150.0],
            "constraint_weight": [0.0],
        },
    ],
}


def combinations(controller: str) -> list[dict[str, Any]]:
    """Every distinct parameter combination of ``controller``'s grids, in grid order."""
    out: list[dict[str, Any]] = []
    for grid in GRIDS[controller]:
        keys = list(grid)
        for values in itertools.product(*grid.values()):
            combo = dict(zip(keys, values))
            if combo not in out:
                out.append(combo)
    return out


def evaluate(controller: str, params: dict[str, Any]) -> dict[str, Any]:
    """Score one combination over the seeds (module docstring)."""
    from trackmpc.control.registry import ControllerChoice
    from trackmpc.scenario.run import run

    per_seed = []
    qualified = True
    for seed in SEEDS:
        result = run(SCENARIO, ControllerChoice(name=controller, params=params), seed=seed)
        m = result.metrics
        last_status = str(result.log["status"][-1])
        ok = (
            m.constraint_violations == 0
            and m.end_reason == "completed"
            and last_status == "end_of_path"
        )
        qualified &= ok
        per_seed.append(
            {
                "seed": seed,
                "lateral_cm": m.lateral_cm.mean,
                "longitudinal_cm": m.longitudinal_cm.mean,
                "heading_rad": m.heading_rad.mean,
                "ok": ok,
                "score": m.lateral_cm.mean + m.longitudinal_cm.mean + 100.0 * m.heading_rad.mean,
            }
        )
    score = sum(s["score"] for s in per_seed) / len(per_seed)
    return {
        "controller": controller,
        "params": params,
        "qualified": qualified,
        "score": score if qualified else math.inf,
        "raw_score": score,
        "seeds": per_seed,
    }


def _evaluate(args: tuple[str, dict[str, Any]]) -> dict[str, Any]:
    return evaluate(*args)


def search(
    controller: str, workers: int = 1, known: list[dict[str, Any]] | None = None
) -> list[dict[str, Any]]:
    """Every combination's result, best first (ties: grid order); results in ``known`` (an
    earlier run's, same scenario and seeds) are reused instead of run again."""
    combos = combinations(controller)
    reuse = {json.dumps(r["params"], sort_keys=True): r for r in known or []}
    jobs = [(controller, p) for p in combos if json.dumps(p, sort_keys=True) not in reuse]
    if workers > 1 and len(jobs) > 1:
        with ProcessPoolExecutor(max_workers=workers) as pool:
            fresh = list(pool.map(_evaluate, jobs))
    else:
        fresh = [_evaluate(j) for j in jobs]
    reuse.update({json.dumps(r["params"], sort_keys=True): r for r in fresh})
    results = [reuse[json.dumps(p, sort_keys=True)] for p in combos]
    order = sorted(range(len(results)), key=lambda i: (results[i]["score"], i))
    return [results[i] for i in order]


def main(argv: list[str] | None = None) -> dict[str, Any]:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument(
        "--controller",
        action="append",
        choices=sorted(GRIDS),
        help="controller(s) to tune (default: all)",
    )
    parser.add_argument("--workers", type=int, default=1)
    parser.add_argument("--top", type=int, default=5, help="rows printed per controller")
    parser.add_argument("--json", action="store_true", help="print every result as JSON")
    parser.add_argument(
        "--out", help="also write every result so far to this JSON file after each controller"
    )
    parser.add_argument(
        "--resume",
        help="reuse the results in this JSON file (an earlier "
        "--out or --json output) for combinations it has",
    )
    args = parser.parse_args(argv)
    known = json.loads(Path(args.resume).read_text()) if args.resume else {}
    out: dict[str, Any] = {}
    for name in args.controller or list(GRIDS):
        ranked = search(name, args.workers, known.get(name))
        out[name] = ranked
        if args.out:
            Path(args.out).write_text(json.dumps(out, indent=2, default=str))
        if not args.json:
            print(f"{name}: {len(ranked)} combinations on {SCENARIO}, seeds {SEEDS}")
            for r in ranked[: args.top]:
                flag = "" if r["qualified"] else "  (disqualified)"
                print(f"  score {r['raw_score']:7.3f}  {r['params']}{flag}")
    if args.json:
        print(json.dumps(out, indent=2, default=str))
    return out


if __name__ == "__main__":
    main()
