"""What a study leaves in its output folder, and the report of a validation.

:func:`write_outputs` (every file written atomically)::

    preset.yaml       the best trial as a controller preset (trackmpc.analysis.tune.load_preset)
    importance.md     parameter importance (Optuna's PED-ANOVA evaluator) and ranges
    history.png       the optimisation history: every trial's objective, the best so far, the
                      reference controller's level
    trials.csv        one row per trial: state, objective, parameters, entry scores, wall time
    space.yaml        the searched space (a search-space file: ``--space`` reproduces the study)
    summary.md        settings, budget, best parameters, per-entry scores against the reference,
                      importance, and the command that reproduces the study

:func:`write_validation`: ``validation.md`` and ``validation.csv`` (one row per entry: the
controller's and the reference's mean metrics, the entry's score) and ``runs.csv`` (every run).
"""

from __future__ import annotations

import io
import math
import shlex
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
import yaml

from trackmpc.control.registry import ControllerChoice
from trackmpc.errors import TuneError
from trackmpc.io.files import OutputFolder
from trackmpc.scenario.preset import write_preset

__all__ = [
    "STUDY_FILES",
    "VALIDATION_FILES",
    "best_choice",
    "history_png",
    "importance",
    "reproduce_commands",
    "validation_table",
    "write_outputs",
    "write_validation",
]

_MIN_TRIALS_FOR_IMPORTANCE = 5


def _settings(study: Any) -> dict[str, Any]:
    settings = study.user_attrs.get("settings")
    if settings is None:
        raise TuneError(
            f"study {study.study_name!r} was not made by trackmpc tune (it records no settings)"
        )
    return dict(settings)


def _complete(study: Any) -> list[Any]:
    from optuna.trial import TrialState

    return [t for t in study.trials if t.state == TrialState.COMPLETE]


def best_choice(study: Any) -> ControllerChoice:
    """The best complete trial's controller and parameters."""
    if not _complete(study):
        raise TuneError(f"study {study.study_name!r} has no complete trial yet")
    return ControllerChoice(
        name=_settings(study)["controller"], params=study.best_trial.user_attrs["params"]
    )


def importance(study: Any) -> dict[str, float] | str:
    """Parameter importances (sum 1; Optuna's PED-ANOVA evaluator), or why there are none."""
    from optuna.importance import PedAnovaImportanceEvaluator, get_param_importances

    done = _complete(study)
    if len(done) < _MIN_TRIALS_FOR_IMPORTANCE:
        return f"needs at least {_MIN_TRIALS_FOR_IMPORTANCE} complete trials ({len(done)} so far)"
    try:
        return dict(get_param_importances(study, evaluator=PedAnovaImportanceEvaluator()))
    except (RuntimeError, ValueError) as exc:  # e.g. every trial with the same value
        return f"not available: {exc}"


def _trial_values(study: Any) -> tuple[list[tuple[int, float]], list[tuple[int, float]]]:
    from optuna.trial import TrialState

    done, pruned = [], []
    for t in study.trials:
        if t.state == TrialState.COMPLETE and t.value is not None:
            done.append((t.number, float(t.value)))
        elif t.state == TrialState.PRUNED and t.intermediate_values:
            pruned.append((t.number, float(t.intermediate_values[max(t.intermediate_values)])))
    return done, pruned


def history_png(study: Any) -> bytes:
    """The optimisation history as PNG bytes (module docstring)."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure
    from matplotlib.ticker import MaxNLocator

    from trackmpc.analysis.tune.objective import parse_objective, reference_level

    settings = _settings(study)
    obj = settings["objective"]
    done, pruned = _trial_values(study)
    fig = Figure(figsize=(8.0, 4.6), dpi=130, layout="constrained")
    FigureCanvasAgg(fig)
    ax = fig.add_subplot()
    if done:
        x, y = np.array(done).T
        ax.plot(x, y, "o", color="#0072B2", ms=5, label="complete trial")
        best = np.minimum.accumulate(y)
        last = max(n for n, _ in done + pruned)  # carry the best to the last trial drawn
        ax.step(
            np.append(x, last),
            np.append(best, best[-1]),
            where="post",
            color="#D55E00",
            lw=1.8,
            label="best so far",
        )
        first = [
            (t.number, t.value)
            for t in study.trials
            if t.user_attrs.get("origin") == "defaults" and t.value is not None
        ]
        if first:
            ax.plot(*zip(*first), "*", color="#009E73", ms=13, label="default parameters")
    if pruned:
        px, py = np.array(pruned).T
        ax.plot(px, py, "x", color="0.45", ms=6, label="pruned (last report)")
    if obj.get("reference"):
        level = reference_level(parse_objective(obj["expression"], reference=obj["reference"]))
        ax.axhline(level, color="black", ls="--", lw=1.1, label=f"{obj['reference']} (reference)")
    values = [v for _, v in done + pruned]
    if values and min(values) > 0 and max(values) / min(values) > 20:
        ax.set_yscale("log")
    ax.set_xlabel("trial")
    ax.xaxis.set_major_locator(MaxNLocator(integer=True))
    norm = f", normalised by {obj['reference']}" if obj.get("reference") else ""
    ax.set_ylabel(f"objective{norm}")
    ax.set_title(f"{study.study_name}: {obj['expression']} on set {settings['set']}", fontsize=10)
    ax.grid(True, alpha=0.3)
    if done or pruned:
        fig.legend(fontsize=8, loc="outside lower center", ncols=5, frameon=False)
    buf = io.BytesIO()
    fig.savefig(buf, format="png")
    return buf.getvalue()


def reproduce_commands(study: Any, out_dir: str | Path, space_file: str | Path) -> list[str]:
    """The ``trackmpc tune`` commands that reproduce this study from scratch in ``out_dir`` (a
    fresh folder, so a new storage): one per session of the study, each with that session's
    sampler settings (a session seeds its sampler from the number of trials before it,
    :mod:`trackmpc.analysis.tune.study`); ``space_file`` holds the searched space."""
    s = _settings(study)
    obj = s["objective"]
    sessions = list(study.user_attrs.get("sessions", []))
    ends = [x["start"] for x in sessions[1:]] + [len(study.trials)]
    common = [
        "--set",
        s.get("set_source") or s["set"],
        "--objective",
        obj["expression"],
        "--reference",
        obj["reference"] or "none",
        "--space",
        str(space_file),
        "--study-name",
        study.study_name,
        "--out",
        str(out_dir),
    ]
    if s.get("seeds") is not None:
        common += ["--seeds", str(s["seeds"])]
    if s.get("duration_s") is not None:
        common += ["--duration", format(s["duration_s"], "g")]
    if s.get("deadline_s") is not None:
        common += ["--deadline-s", format(s["deadline_s"], "g")]
    for key, flag in (
        ("violation_penalty", "--violation-penalty"),
        ("deadline_penalty", "--deadline-penalty"),
        ("failure_score", "--failure-score"),
    ):
        common += [flag, format(obj[key], "g")]
    commands = []
    for session, end in zip(sessions, ends):
        args = [
            "trackmpc",
            "tune",
            s["controller"],
            "--trials",
            str(end - session["start"]),
            "--seed",
            str(session["seed"]),
            "--startup-trials",
            str(session["startup_trials"]),
        ] + common
        args += [] if session["prune"] else ["--no-prune"]
        args += [] if session["default_trial"] else ["--no-default-trial"]
        commands.append(" ".join(shlex.quote(a) for a in args))
    return commands


def _counts(study: Any) -> dict[str, int]:
    out: dict[str, int] = {}
    for t in study.trials:
        out[t.state.name] = out.get(t.state.name, 0) + 1
    return out


def _trials_frame(study: Any) -> pd.DataFrame:
    rows = []
    for t in study.trials:
        row: dict[str, Any] = {
            "number": t.number,
            "state": t.state.name,
            "value": t.value,
            "origin": t.user_attrs.get("origin", "sampler"),
            "entries_done": len(t.user_attrs.get("entry_scores", {})),
            "wall_s": t.user_attrs.get("wall_s"),
        }
        row.update({f"param:{k}": v for k, v in t.params.items()})
        row.update({f"score:{k}": v for k, v in t.user_attrs.get("entry_scores", {}).items()})
        rows.append(row)
    return pd.DataFrame(rows)


def _md_table(header: Sequence[str], rows: Sequence[Sequence[Any]]) -> str:
    lines = ["| " + " | ".join(header) + " |", "|" + "|".join("---" for _ in header) + "|"]
    lines += ["| " + " | ".join(str(c) for c in r) + " |" for r in rows]
    return "\n".join(lines)


def _num(x: Any, digits: int = 4) -> str:
    if isinstance(x, (int, np.integer)) and not isinstance(x, bool):
        return str(int(x))
    if isinstance(x, (float, np.floating)):
        return f"{float(x):.{digits}g}" if math.isfinite(float(x)) else "n/a"
    return str(x)


def _importance_md(study: Any, settings: Mapping[str, Any]) -> str:
    imp = importance(study)
    dims = settings["space"]["dimensions"]
    if isinstance(imp, str):
        return f"Parameter importance: {imp}."
    rows = []
    for name, value in sorted(imp.items(), key=lambda kv: -kv[1]):
        d = dims.get(name, {})
        rng = (
            ", ".join(map(str, d["choices"]))
            if "choices" in d
            else f"[{d.get('low'):g}, {d.get('high'):g}]{' log' if d.get('log') else ''}"
        )
        rows.append([name, f"{value:.3f}", rng, ", ".join(d.get("targets", []))])
    return (
        "Parameter importance (Optuna's PED-ANOVA evaluator over the complete trials; sums "
        "to 1):\n\n" + _md_table(["dimension", "importance", "range", "sets"], rows)
    )


def _entries_md(study: Any, settings: Mapping[str, Any]) -> str:
    best = study.best_trial
    scores = best.user_attrs.get("entry_scores", {})
    means = best.user_attrs.get("entry_means", {})
    ref = study.user_attrs.get("reference_means", {})
    from trackmpc.analysis.tune.objective import parse_objective

    metrics = [t.metric for t in parse_objective(settings["objective"]["expression"]).terms]
    header = ["entry", "score"] + [f"{m} (best / ref)" for m in metrics]
    rows = []
    for entry in settings["entries"]:
        cells = [entry, _num(scores.get(entry, math.nan))]
        for m in metrics:
            cells.append(
                f"{_num(means.get(entry, {}).get(m, math.nan))} / "
                f"{_num(ref.get(entry, {}).get(m, math.nan))}"
            )
        rows.append(cells)
    return _md_table(header, rows)


def _summary(study: Any, storage: str, out_dir: Path) -> str:
    from trackmpc.analysis.tune.objective import parse_objective, reference_level

    s = _settings(study)
    obj = s["objective"]
    level = reference_level(parse_objective(obj["expression"], reference=obj["reference"]))
    lines = (
        [f"# Tuning study `{study.study_name}`", ""]
        + _settings_lines(study, s, storage, level)
        + [""]
    )
    if not _complete(study):
        return "\n".join([*lines, "No complete trial yet.", ""])
    best = study.best_trial
    change = ""
    if obj["reference"]:
        change = f" ({100.0 * (best.value / level - 1.0):+.1f} % against the reference)"
    commands = reproduce_commands(study, f"{out_dir}-reproduced", out_dir / "space.yaml")
    validate = (
        f"trackmpc tune --validate {out_dir / 'preset.yaml'} --set validate "
        f"--out {out_dir / 'validate'}"
    )
    params = [[k, v] for k, v in best.user_attrs["params"].items()]
    lines += [
        f"## Best: trial {best.number}, objective {best.value:.4g}{change}",
        "",
        _md_table(["parameter", "value"], params),
        "",
        "## Per entry (best trial; the reference's means for comparison)",
        "",
        _entries_md(study, s),
        "",
        "## Parameter importance",
        "",
        _importance_md(study, s),
        "",
        "## Reproduce",
        "",
        (
            "In a fresh folder (a new storage) these commands, one per session of the study, "
            "give the same trials (seeded sampler, seeded runs):"
        ),
        "",
        "```",
        *(commands or ["(this study does not record its sessions)"]),
        "```",
        "",
        "Check the preset on the validate set, and report the test set:",
        "",
        "```",
        validate,
        "```",
        "",
    ]
    return "\n".join(lines)


def _settings_lines(study: Any, s: Mapping[str, Any], storage: str, level: float) -> list[str]:
    obj = s["objective"]
    seeds = "all declared" if s["seeds"] is None else s["seeds"]
    norm = (
        f"normalised per entry by `{obj['reference']}` (which scores {level:g})"
        if obj["reference"]
        else "not normalised"
    )
    length = (
        "the scenarios' own" if s["duration_s"] is None else f"{s['duration_s']:g} s (shortened)"
    )
    counts = ", ".join(f"{n} {k.lower()}" for k, n in sorted(_counts(study).items()))
    return [
        f"- controller: `{s['controller']}`",
        (
            f"- set: `{s['set']}` (digest {s['set_digest']}; {len(s['entries'])} entries; "
            f"seeds per entry: {seeds})"
        ),
        (
            f"- objective (minimised): `{obj['expression']}`, {norm}; constraint-violation penalty "
            f"{obj['violation_penalty']:g}, deadline-miss penalty {obj['deadline_penalty']:g}, "
            f"failed-run score {obj['failure_score']:g}"
        ),
        f"- run length: {length}; step deadline: "
        + ("the scenarios'" if s.get("deadline_s") is None else f"{s['deadline_s']:g} s"),
        (
            f"- sampler: TPE (multivariate, seed {s['sampler_seed']}); pruner: median of the "
            "trials' running objective after each entry; sessions: "
            f"{len(study.user_attrs.get('sessions', []))}"
        ),
        f"- storage: `{storage}`; trials: {len(study.trials)} ({counts})",
    ]


#: The files of a study, by kind (``preset``, ``history`` and ``importance`` once a trial is
#: complete).
STUDY_FILES = {
    "summary": "summary.md",
    "trials": "trials.csv",
    "space": "space.yaml",
    "preset": "preset.yaml",
    "history": "history.png",
    "importance": "importance.md",
}


def write_outputs(study: Any, out_dir: str | Path | OutputFolder, storage: str) -> dict[str, Path]:
    """Write the study's files (module docstring); returns them by kind.  Without a complete
    trial only ``trials.csv``, ``space.yaml`` and ``summary.md`` are written.  They join the
    folder's manifest: the files of an earlier session of the study are replaced, a file
    trackmpc did not write is never replaced."""
    from trackmpc._version import __version__

    out = out_dir if isinstance(out_dir, OutputFolder) else OutputFolder(out_dir, resume=True)
    complete = _complete(study)
    kinds = [k for k in STUDY_FILES if complete or k in ("summary", "trials", "space")]
    out.claim_all(STUDY_FILES[kind] for kind in kinds)  # every clash before the first write
    s = _settings(study)
    paths = {
        "trials": out.write_text(STUDY_FILES["trials"], _trials_frame(study).to_csv(index=False)),
        "space": out.write_text(
            STUDY_FILES["space"],
            yaml.safe_dump({"controller": s["controller"], **s["space"]}, sort_keys=False),
        ),
    }
    if complete:
        best = study.best_trial
        obj = s["objective"]
        paths["preset"] = write_preset(
            out.claim(STUDY_FILES["preset"]),
            best_choice(study),
            name=f"{s['controller']}-tuned",
            description=f"{s['controller']} tuned by trackmpc tune on set {s['set']} "
            f"(trial {best.number} of study {study.study_name})",
            tuned={
                "study": study.study_name,
                "storage": storage,
                "trial": best.number,
                "value": best.value,
                "objective": obj["expression"],
                "reference": obj["reference"],
                "set": s["set"],
                "set_digest": s["set_digest"],
                "seeds": s["seeds"],
                "duration_s": s["duration_s"],
                "trials": len(study.trials),
                "trackmpc": __version__,
            },
        )
        paths["history"] = out.write_bytes(STUDY_FILES["history"], history_png(study))
        paths["importance"] = out.write_text(
            STUDY_FILES["importance"], _importance_md(study, s) + "\n"
        )
    paths["summary"] = out.write_text(STUDY_FILES["summary"], _summary(study, storage, out.root))
    return paths


# -- validation -----------------------------------------------------------------------------------
def validation_table(v: Any) -> pd.DataFrame:
    """One row per entry of a :class:`~trackmpc.analysis.tune.study.Validation`: shape, load, soil,
    runs, failed and violating runs, the controller's and the reference's mean of every
    objective metric, the entry's score."""
    rows = []
    for entry in v.scenario_set.entries:
        info = entry.info()
        runs = v.rows[entry.name]
        row: dict[str, Any] = {
            "entry": entry.name,
            "shape": info.shape,
            "payload_kg": info.payload_kg,
            "plant": info.plant,
            "soil": info.soil,
            "runs": len(runs),
            "failed": sum(
                r.get("status") != "ok" or r.get("end_reason") != "completed" for r in runs
            ),
            "violating": sum(int(r.get("constraint_violations") or 0) > 0 for r in runs),
            "score": v.entry_scores[entry.name],
        }
        for m, value in v.objective.means(runs).items():
            row[m] = value
        if entry.name in v.reference_rows:
            for m, value in v.objective.means(v.reference_rows[entry.name]).items():
                row[f"{m} ({v.objective.reference})"] = value
        rows.append(row)
    return pd.DataFrame(rows)


#: The files of a validation, by kind.
VALIDATION_FILES = {"table": "validation.csv", "report": "validation.md", "runs": "runs.csv"}


def write_validation(v: Any, out_dir: str | Path | OutputFolder) -> dict[str, Path]:
    """``validation.md``, ``validation.csv`` and ``runs.csv`` of a validation (atomic), in an
    output folder whose manifest they join (a file trackmpc did not write is never replaced)."""
    out = out_dir if isinstance(out_dir, OutputFolder) else OutputFolder(out_dir, resume=True)
    out.claim_all(VALIDATION_FILES.values())
    table = validation_table(v)
    paths = {"table": out.write_text(VALIDATION_FILES["table"], table.to_csv(index=False))}
    runs = pd.DataFrame([dict(r, entry=name) for name, rs in v.rows.items() for r in rs])
    paths["runs"] = out.write_text(VALIDATION_FILES["runs"], runs.to_csv(index=False))
    obj = v.objective
    params = f"`{dict(v.choice.params)}`" if v.choice.params else "the controller's defaults"
    norm = f" normalised by `{obj.reference}`" if obj.reference else ""
    head = [
        (f"# `{v.choice.name}` on set `{v.scenario_set.name}` (role {v.scenario_set.role.value})"),
        "",
        f"- parameters: {params}",
        f"- objective `{obj.expression}`{norm}: **{v.value:.4g}**",
        "",
    ]
    body = _md_table(
        list(table.columns), [[_num(c) for c in r] for r in table.itertuples(index=False)]
    )
    paths["report"] = out.write_text(
        VALIDATION_FILES["report"], "\n".join(head) + "\n" + body + "\n"
    )
    return paths
