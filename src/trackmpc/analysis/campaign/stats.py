"""Statistics of a campaign's results table: per (scenario, grid point, variant) means with
bootstrap confidence intervals, and paired differences to a baseline variant with Wilcoxon
signed-rank tests (:func:`summarise`).
"""

from __future__ import annotations

import math
import warnings
import zlib
from collections.abc import Sequence
from typing import Any

import numpy as np
import pandas as pd

from trackmpc.analysis.campaign.spec import _canonical_json
from trackmpc.analysis.campaign.store import METRIC_COLUMNS, grid_columns
from trackmpc.errors import CampaignError

__all__ = ["DEFAULT_INDICATORS", "paired_wilcoxon", "summarise"]

#: Indicators :func:`summarise` reports by default.
DEFAULT_INDICATORS: tuple[str, ...] = (
    "tracking_cm_mean",
    "lateral_cm_mean",
    "lateral_cm_max",
    "longitudinal_cm_mean",
    "heading_rad_mean",
    "solve_ms_p99",
)


def _rng(seed: int, *label: Any) -> np.random.Generator:
    """A generator keyed by the group it serves, so results do not depend on iteration order."""
    return np.random.default_rng([int(seed), zlib.crc32(_canonical_json(list(label)).encode())])


def _bootstrap_ci(values: np.ndarray, n_boot: int, rng: np.random.Generator) -> tuple[float, float]:
    """95 % percentile-bootstrap interval of the mean (NaN for fewer than 2 values)."""
    n = values.size
    if n < 2 or n_boot < 1:
        return math.nan, math.nan
    means = values[rng.integers(0, n, size=(n_boot, n))].mean(axis=1)
    lo, hi = np.percentile(means, [2.5, 97.5])
    return float(lo), float(hi)


def paired_wilcoxon(diffs: np.ndarray) -> tuple[float, str]:
    """Two-sided Wilcoxon signed-rank p-value of paired differences (zeros dropped) and a note;
    NaN below 6 pairs (p < 0.05 is out of reach) or when every difference is zero."""
    from scipy.stats import wilcoxon

    n = diffs.size
    if n < 6:
        return math.nan, (
            f"{n} pairs: too few for a Wilcoxon test (n < 6 cannot reach p < 0.05 two-sided)"
        )
    if np.all(diffs == 0):
        return math.nan, "all paired differences are zero"
    zeros = int(np.sum(diffs == 0))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        p = float(wilcoxon(diffs).pvalue)
    return p, (f"{zeros} zero differences dropped" if zeros else "")


def summarise(
    df: pd.DataFrame,
    baseline: str = "conventional",
    indicators: Sequence[str] = DEFAULT_INDICATORS,
    n_boot: int = 2000,
    seed: int = 0,
    by: Sequence[str] | None = None,
) -> pd.DataFrame:
    """Per (scenario, grid point, variant) and indicator: mean with a 95 % bootstrap CI, and the
    paired difference to ``baseline`` over the same seeds with a Wilcoxon signed-rank p-value.

    Only ``status == "ok"`` runs with a finite indicator value count.  Pairs are matched on
    ``seed_index`` within a (scenario, grid point), so both members saw the same noise.  The CI is
    the 2.5/97.5 percentiles of ``n_boot`` bootstrap means (resampled with a generator seeded by
    ``seed`` and the group, so results do not depend on the group order); the test is
    ``scipy.stats.wilcoxon`` on the differences (two-sided, zero differences dropped).  With fewer
    than 6 pairs, or all differences zero, the p-value is NaN and ``note`` says why.

    Returns one row per (group, indicator) with the columns: the group columns, ``indicator,
    n, n_failed, mean, std, ci_low, ci_high, baseline, n_pairs, diff_mean, diff_ci_low,
    diff_ci_high, diff_pct, p_value, note`` (``diff = variant - baseline``; ``diff_pct`` relative
    to the baseline's mean over the same pairs).  ``by`` overrides the point columns (default:
    ``scenario`` and the grid columns).
    """
    point_cols = list(by) if by is not None else ["scenario", *grid_columns(df)]
    missing = [c for c in (*point_cols, "variant", "seed_index", "status") if c not in df.columns]
    if missing:
        raise CampaignError(f"results table has no column(s) {', '.join(missing)}")
    unknown = [i for i in indicators if i not in df.columns]
    if unknown:
        numeric = [c for c in df.columns if c in METRIC_COLUMNS]
        raise CampaignError(
            f"indicator(s) {', '.join(unknown)} not in the table; choose from {', '.join(numeric)}"
        )
    variants = list(dict.fromkeys(df["variant"]))
    if baseline not in variants:
        raise CampaignError(
            f"baseline {baseline!r} is not a variant of the table ({', '.join(variants) or 'none'})"
        )
    if "run_index" in df.columns:
        df = df.sort_values("run_index", kind="stable")
    ok = df["status"] == "ok"
    rows: list[dict[str, Any]] = []
    for point, group in df.groupby(point_cols, sort=False, dropna=False):
        point = point if isinstance(point, tuple) else (point,)
        point_map = dict(zip(point_cols, point))
        base_rows = group[(group["variant"] == baseline) & ok.loc[group.index]]
        for variant, runs in group.groupby("variant", sort=False):
            good = runs[ok.loc[runs.index]]
            for ind in indicators:
                vals = pd.to_numeric(good[ind], errors="coerce").astype(float)
                vals = vals[np.isfinite(vals)]
                label = (list(map(str, point)), str(variant), ind)
                values = vals.to_numpy()
                lo, hi = _bootstrap_ci(values, n_boot, _rng(seed, "mean", *label))
                row: dict[str, Any] = dict(point_map)
                row.update(
                    variant=variant,
                    indicator=ind,
                    n=int(values.size),
                    n_failed=int((runs["status"] != "ok").sum()),
                    mean=float(values.mean()) if values.size else math.nan,
                    std=float(values.std(ddof=1)) if values.size > 1 else math.nan,
                    ci_low=lo,
                    ci_high=hi,
                    baseline=baseline,
                )
                if variant == baseline:
                    row.update(
                        n_pairs=int(values.size),
                        diff_mean=math.nan,
                        diff_ci_low=math.nan,
                        diff_ci_high=math.nan,
                        diff_pct=math.nan,
                        p_value=math.nan,
                        note="baseline",
                    )
                else:
                    a = pd.Series(vals.to_numpy(), index=good.loc[vals.index, "seed_index"])
                    b = pd.to_numeric(base_rows[ind], errors="coerce").astype(float)
                    b = pd.Series(b.to_numpy(), index=base_rows["seed_index"].to_numpy())
                    b = b[np.isfinite(b)]
                    common = [s for s in a.index if s in b.index]
                    d = a.loc[common].to_numpy() - b.loc[common].to_numpy()
                    dlo, dhi = _bootstrap_ci(d, n_boot, _rng(seed, "diff", *label))
                    p, note = paired_wilcoxon(d)
                    unpaired = int(values.size - len(common))
                    if unpaired:
                        left_out = f"{unpaired} runs without a baseline pair left out"
                        note = f"{note}; {left_out}" if note else left_out
                    bmean = float(b.loc[common].mean()) if common else math.nan
                    row.update(
                        n_pairs=len(common),
                        diff_mean=float(d.mean()) if d.size else math.nan,
                        diff_ci_low=dlo,
                        diff_ci_high=dhi,
                        diff_pct=(
                            100.0 * float(d.mean()) / bmean if d.size and bmean != 0 else math.nan
                        ),
                        p_value=p,
                        note=note,
                    )
                rows.append(row)
    columns = [
        *point_cols,
        "variant",
        "indicator",
        "n",
        "n_failed",
        "mean",
        "std",
        "ci_low",
        "ci_high",
        "baseline",
        "n_pairs",
        "diff_mean",
        "diff_ci_low",
        "diff_ci_high",
        "diff_pct",
        "p_value",
        "note",
    ]
    return pd.DataFrame(rows, columns=columns)
