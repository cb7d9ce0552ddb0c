"""Figures (trackmpc.plots): files, formats, colours and the data drawn.

Short closed-loop runs (15 s) are simulated once per module; each figure is written as PNG and
SVG and checked for its file signature and size, and the figure builders are checked against the
data they should draw (deviations recomputed here from the log columns, commands and their
increments, limits from the metadata, bar heights from the table).
"""

from __future__ import annotations

import struct
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from trackmpc import plots
from trackmpc.scenario.run import run
from trackmpc.scenario.spec import build, load_scenario

PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"
DURATION_S = 15.0


@pytest.fixture(scope="module")
def paper():
    """paper-sim: the built setup and 15 s runs of both variants."""
    setup = build(load_scenario("paper-sim"))
    logs = {
        v: run("paper-sim", controller=v, duration_s=DURATION_S).log
        for v in ("conventional", "improved")
    }
    return setup, logs


@pytest.fixture(scope="module")
def field():
    """field-50kg (dynamic plant): the reference and 15 s runs of both variants."""
    setup = build(load_scenario("field-50kg"))
    logs = {
        v: run("field-50kg", controller=v, duration_s=DURATION_S).log
        for v in ("conventional", "improved")
    }
    return setup.reference, logs


TABLE = {
    "0 kg": {
        "conventional": {"lateral_cm": 2.0, "longitudinal_cm": 3.0, "heading_rad": 0.02},
        "improved": {"lateral_cm": 1.5, "longitudinal_cm": 2.5, "heading_rad": 0.01},
    },
    "50 kg": {
        "conventional": {"lateral_cm": 4.0, "longitudinal_cm": 5.0, "heading_rad": 0.05},
        "improved": {"lateral_cm": 3.0, "longitudinal_cm": float("nan"), "heading_rad": 0.04},
    },
    "100 kg": {"conventional": {"lateral_cm": 6.0, "longitudinal_cm": 7.0, "heading_rad": 0.07}},
}


def png_size(path: Path) -> tuple[int, int]:
    data = path.read_bytes()
    assert data[:8] == PNG_SIGNATURE
    assert data[12:16] == b"IHDR"
    return struct.unpack(">II", data[16:24])


def check_png(path: Path) -> None:
    assert path.suffix == ".png"
    assert path.stat().st_size > 20_000  # a drawn figure, not an empty canvas
    width, height = png_size(path)
    assert 1000 <= width <= 1600  # ~9 in at 150 dpi: sharp when scaled to README width
    assert 600 <= height <= 2000
    import matplotlib.image

    pixels = matplotlib.image.imread(path)[..., :3]
    assert pixels.std() > 0.05  # not blank


def check_svg(path: Path, colours=()) -> None:
    assert path.suffix == ".svg"
    text = path.read_text()
    assert text.lstrip().startswith("<?xml") and "<svg" in text and text.rstrip().endswith("</svg>")
    for colour in colours:
        assert colour.lower() in text.lower(), f"colour {colour} not drawn"


def no_leftovers(folder: Path) -> None:
    """Atomic writes leave no temporary file behind."""
    assert not [p.name for p in folder.iterdir() if p.name.endswith(".tmp")]


def axes_titled(fig, prefix):
    matches = [ax for ax in fig.axes if ax.get_title(loc="left").startswith(prefix)]
    assert len(matches) == 1, f"no single panel titled {prefix!r}"
    return matches[0]


def lines_with_colour(ax, colour):
    return [line for line in ax.get_lines() if str(line.get_color()).lower() == colour.lower()]


def the_line(ax, colour, n=None):
    """The one line of ``colour`` (with more than one point, or exactly ``n`` points)."""
    lines = [
        line
        for line in lines_with_colour(ax, colour)
        if (len(line.get_ydata()) > 1 if n is None else len(line.get_ydata()) == n)
    ]
    assert len(lines) == 1
    return lines[0]


def distance_to_polyline(px, py, pts):
    """Distance of each point to the polyline ``pts`` (N, 2): the closest of all segments."""
    a, b = pts[:-1], pts[1:]
    ab = b - a
    p = np.stack([px, py], axis=1)[:, None, :]
    u = np.clip(np.sum((p - a) * ab, axis=2) / np.sum(ab * ab, axis=1), 0.0, 1.0)
    closest = a + u[..., None] * ab
    return np.sqrt(np.sum((p - closest) ** 2, axis=2)).min(axis=1)


CONV = plots.VARIANT_COLORS["conventional"]
IMPR = plots.VARIANT_COLORS["improved"]


# ------------------------------------------------------------------------------- files


def test_reference_png_and_svg(paper, tmp_path):
    setup, _ = paper
    out = plots.plot_reference(setup, tmp_path / "fig6.png")
    assert out == tmp_path / "fig6.png"
    check_png(out)
    check_svg(plots.plot_reference(setup, tmp_path / "fig6.svg"))
    no_leftovers(tmp_path)


def test_tracking_png_and_svg(paper, tmp_path):
    setup, logs = paper
    check_png(plots.plot_tracking(logs, setup.reference, tmp_path / "fig7.png"))
    svg = plots.plot_tracking(logs, setup.reference, tmp_path / "fig7", fmt="svg")
    assert svg == tmp_path / "fig7.svg"
    check_svg(svg, colours=(CONV, IMPR))
    no_leftovers(tmp_path)


def test_commands_png_and_svg(paper, tmp_path):
    _, logs = paper
    check_png(plots.plot_commands(logs, tmp_path / "fig8.png"))
    check_svg(plots.plot_commands(logs, tmp_path / "fig8.svg"), colours=(CONV, IMPR))


def test_field_png_and_svg(field, tmp_path):
    reference, logs = field
    check_png(plots.plot_field(logs, reference, tmp_path / "fig10.png", "50 kg payload"))
    check_svg(plots.plot_field(logs, reference, tmp_path / "fig10.svg"), colours=(CONV, IMPR))


def test_payload_summary_png_and_svg(tmp_path):
    check_png(plots.plot_payload_summary(TABLE, tmp_path / "summary.png"))
    check_svg(plots.plot_payload_summary(TABLE, tmp_path / "summary.svg"), colours=(CONV, IMPR))


def test_no_suffix_means_png_and_overwrite_works(tmp_path):
    out = plots.plot_payload_summary(TABLE, tmp_path / "sub" / "summary")
    assert out == tmp_path / "sub" / "summary.png"
    first = out.read_bytes()
    assert plots.plot_payload_summary(TABLE, out) == out
    assert out.read_bytes()[:8] == PNG_SIGNATURE and len(first) > 0
    no_leftovers(out.parent)


@pytest.mark.parametrize(
    "path, fmt", [("fig.pdf", None), ("fig.jpg", None), ("fig", "jpeg"), ("fig.png", "pdf")]
)
def test_bad_format_names_the_allowed_ones(tmp_path, path, fmt):
    with pytest.raises(ValueError, match=r"png or svg"):
        plots.plot_payload_summary(TABLE, tmp_path / path, fmt=fmt)
    assert not list(tmp_path.iterdir())  # rejected before anything is written


def test_suffix_and_fmt_that_disagree_are_rejected(tmp_path):
    with pytest.raises(ValueError, match=r"\.png.*svg"):
        plots.plot_payload_summary(TABLE, tmp_path / "fig.png", fmt="svg")


def test_bad_inputs_raise(paper, tmp_path):
    setup, _ = paper
    with pytest.raises(ValueError, match="non-empty"):
        plots.plot_tracking({}, setup.reference, tmp_path / "x.png")
    with pytest.raises(TypeError, match="not a RunLog"):
        plots.plot_commands({"improved": object()}, tmp_path / "x.png")
    with pytest.raises(ValueError, match="non-empty"):
        plots.plot_payload_summary({}, tmp_path / "x.png")


def test_library_code_leaves_pyplot_alone():
    """Drawing a figure imports no pyplot (no global backend / figure manager state)."""
    code = (
        "import sys, tempfile, pathlib\n"
        "from trackmpc import plots\n"
        "from mpl_toolkits.mplot3d import Axes3D\n"
        "d = pathlib.Path(tempfile.mkdtemp())\n"
        "plots.plot_payload_summary({'0 kg': {'improved': {'lateral_cm': 1.0}}}, d / 'a')\n"
        "assert 'matplotlib.pyplot' not in sys.modules, 'pyplot imported'\n"
    )
    result = _python(code)
    assert result.returncode == 0, result.stderr
    assert result.stdout == ""  # library code prints nothing


def test_campaign_and_reliability_import_matplotlib_only_to_draw():
    """Their figures live in trackmpc.plots; importing the packages leaves matplotlib alone."""
    code = (
        "import sys\n"
        "import trackmpc.analysis.campaign, trackmpc.analysis.reliability\n"
        "assert 'matplotlib' not in sys.modules, 'matplotlib imported'\n"
        "import trackmpc.plots.reliability\n"
        "assert 'matplotlib' in sys.modules\n"
    )
    result = _python(code)
    assert result.returncode == 0, result.stderr


def _python(code: str) -> subprocess.CompletedProcess:
    """Run ``code`` in a fresh interpreter (nothing imported yet)."""
    return subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, timeout=60, check=False
    )


# ------------------------------------------------------------------------------- colours


def test_variant_colours_are_fixed_and_unknown_variants_get_spare_ones():
    assert plots.variant_color("conventional") == CONV
    assert plots.variant_color("improved") == IMPR
    assert CONV != IMPR
    first = plots.variant_color("my-variant")
    second = plots.variant_color("other", taken=[first])
    assert first not in plots.VARIANT_COLORS.values()
    assert second not in (first, *plots.VARIANT_COLORS.values())
    assert plots.variant_label("improved") == "Improved NMPC"
    assert plots.variant_label("my-variant") == "my-variant"


def test_missing_variant_colour_still_works(paper, tmp_path):
    setup, logs = paper
    renamed = {
        "my-variant": logs["improved"],
        "conventional": logs["conventional"],
        "another": logs["improved"],
    }
    spare = plots.variant_color("my-variant")
    out = plots.plot_tracking(renamed, setup.reference, tmp_path / "custom.svg")
    check_svg(out, colours=(CONV, spare))
    fig = plots.commands_figure(renamed)
    colours = {str(line.get_color()).lower() for ax in fig.axes for line in ax.get_lines()}
    assert len({CONV.lower(), spare.lower()} & colours) == 2
    assert len(colours - {"0.35", "0.6"}) == 3  # three distinct variant colours
    check_png(plots.plot_field(renamed, setup.reference, tmp_path / "custom.png"))


# ------------------------------------------------------------------------------- data drawn


def test_tracking_panels_draw_the_runs(paper):
    setup, logs = paper
    fig = plots.tracking_figure(logs, setup.reference)
    assert "paper-sim" in fig.get_suptitle()
    log = logs["conventional"]
    # (b): the signed cross-track distance in cm, recomputed from the path directly
    ax_b = axes_titled(fig, "(b)")
    y = the_line(ax_b, CONV).get_ydata()
    pts = setup.reference.points
    px, py = log["true_x_m"], log["true_y_m"]
    d = distance_to_polyline(px, py, pts)
    np.testing.assert_allclose(np.abs(y), 100 * d, atol=1e-4)
    assert "cm" in ax_b.get_ylabel()
    # (c): heading in degrees with the dashed black reference
    ax_c = axes_titled(fig, "(c)")
    np.testing.assert_allclose(the_line(ax_c, CONV).get_ydata(), np.degrees(log["true_theta_rad"]))
    ref_line = the_line(ax_c, "black")
    assert ref_line.get_linestyle() == "--"
    np.testing.assert_allclose(ref_line.get_ydata(), np.degrees(log["ref_theta_rad"]))
    # (d): wrapped heading deviation in rad
    ax_d = axes_titled(fig, "(d)")
    err = np.angle(np.exp(1j * (log["true_theta_rad"] - log["ref_theta_rad"])))
    np.testing.assert_allclose(the_line(ax_d, CONV).get_ydata(), err, atol=1e-12)
    # (e): solve times on a log axis with the 100 ms deadline
    ax_e = axes_titled(fig, "(e)")
    assert ax_e.get_yscale() == "log"
    assert any(
        np.allclose(line.get_ydata(), 100.0)
        for line in ax_e.get_lines()
        if len(line.get_ydata()) == 2
    )
    solve = the_line(ax_e, IMPR, n=len(logs["improved"])).get_ydata()
    positive = logs["improved"]["solve_ms"] > 0
    np.testing.assert_allclose(solve[positive], logs["improved"]["solve_ms"][positive])
    # (a): both true paths and the whole reference
    ax_a = axes_titled(fig, "(a)")
    np.testing.assert_allclose(the_line(ax_a, IMPR).get_xdata(), logs["improved"]["true_x_m"])
    assert len(the_line(ax_a, "black").get_xdata()) == len(pts)


def test_commands_panels_draw_commands_increments_and_limits(paper):
    _, logs = paper
    fig = plots.commands_figure(logs)
    assert len(fig.axes) == 8  # small multiples: 2 rows (command, increment) per variant
    for name, colour, letters in (("conventional", CONV, "abcd"), ("improved", IMPR, "efgh")):
        log = logs[name]
        vmax, dvmax = log.metadata["max_speed_mps"], log.metadata["max_increment_mps"]
        label = plots.variant_label(name)
        for letter, (column, side, increment) in zip(
            letters,
            (
                ("cmd_v_sl_mps", "left", False),
                ("cmd_v_sr_mps", "right", False),
                ("cmd_v_sl_mps", "left", True),
                ("cmd_v_sr_mps", "right", True),
            ),
        ):
            what = "increment" if increment else "command"
            ax = axes_titled(fig, f"({letter}) {label}, {side} track: {what}")
            expected = np.asarray(log[column])
            if increment:
                expected = expected - np.concatenate([[0.0], expected[:-1]])
            np.testing.assert_allclose(the_line(ax, colour).get_ydata(), expected)
            # each variant has panels of its own: no other run drawn over it (issue 10)
            other = IMPR if colour == CONV else CONV
            assert not lines_with_colour(ax, other)
            limit = dvmax if increment else vmax
            levels = sorted(
                float(line.get_ydata()[0]) for line in ax.get_lines() if line.get_linestyle() == ":"
            )
            assert levels == pytest.approx([-limit, limit])
            lo, hi = ax.get_ylim()
            assert lo < -limit and hi > limit  # the limits are visible
            # the data respect the limits the figure shows (the controller's contract)
            assert np.all(np.abs(expected[log["status"] == "ok"]) <= limit + 1e-9)


def _overlapping(labels):
    boxes = [t.get_window_extent() for t in labels if t.get_text()]
    return [(a, b) for i, a in enumerate(boxes) for b in boxes[i + 1 :] if a.overlaps(b)]


def test_tracking_zoom_tick_labels_do_not_overlap(paper):
    setup, logs = paper
    fig = plots.tracking_figure(logs, setup.reference)
    fig.canvas.draw()
    zoom = axes_titled(fig, "(a\u2032)")
    assert not _overlapping(zoom.get_xticklabels()) and not _overlapping(zoom.get_yticklabels())
    assert "(cm)" in zoom.get_xlabel()
    # the zoom shows the same paths, as offsets in cm from its centre
    x = the_line(zoom, IMPR).get_xdata()
    offset = 100 * logs["improved"]["true_x_m"] - x
    np.testing.assert_allclose(offset, offset[0], atol=1e-9)


def test_run_figure_draws_paths_deviations_and_commands_with_limits(paper, tmp_path):
    setup, logs = paper
    fig = plots.run_figure(logs, setup.reference)
    log = logs["conventional"]
    dx, dy = log["true_x_m"] - log["ref_x_m"], log["true_y_m"] - log["ref_y_m"]
    th = log["ref_theta_rad"]
    np.testing.assert_allclose(
        the_line(axes_titled(fig, "(b)"), CONV).get_ydata(),
        100 * (-np.sin(th) * dx + np.cos(th) * dy),
    )
    err = np.angle(np.exp(1j * (log["true_theta_rad"] - th)))
    np.testing.assert_allclose(the_line(axes_titled(fig, "(c)"), CONV).get_ydata(), err, atol=1e-12)
    ax_d = axes_titled(fig, "(d)")
    conv = lines_with_colour(ax_d, CONV)
    assert [line.get_linestyle() for line in conv] == ["-", "--"]
    np.testing.assert_allclose(conv[1].get_ydata(), log["cmd_v_sr_mps"])
    assert max(line.get_linewidth() for line in conv) > max(
        line.get_linewidth() for line in lines_with_colour(ax_d, IMPR)
    )  # both stay visible
    levels = sorted(
        float(line.get_ydata()[0]) for line in ax_d.get_lines() if line.get_linestyle() == ":"
    )
    assert levels == pytest.approx([-0.6, 0.6])
    check_png(plots.plot_run(logs, setup.reference, tmp_path / "run.png"))
    check_svg(
        plots.plot_run({"improved": logs["improved"]}, setup.reference, tmp_path / "run.svg"),
        colours=(IMPR,),
    )


def test_campaign_axes_name_the_indicator_in_words():
    from trackmpc.analysis.campaign.labels import indicator_label
    from trackmpc.plots.campaign import campaign_distribution_figure

    assert indicator_label("tracking_cm_mean") == "Mean tracking deviation (cm)"
    assert indicator_label("lateral_cm_max") == "Maximum lateral deviation (cm)"
    assert indicator_label("solve_ms_p99") == "99th-percentile OCP solve time (ms)"
    assert indicator_label("something_else") == "something_else"
    import pandas as pd

    df = pd.DataFrame(
        {
            "variant": ["a", "a", "b", "b"],
            "payload.mass_kg": [0, 0, 0, 0],
            "heading_rad_mean": [0.01, 0.02, 0.015, 0.03],
        }
    )
    fig = campaign_distribution_figure(df, ["payload.mass_kg"], ["a", "b"], "heading_rad_mean", "t")
    assert fig.axes[0].get_ylabel() == "Mean heading deviation (rad)"


def test_field_panels_draw_deviations_in_the_reference_frame(field):
    reference, logs = field
    fig = plots.field_figure(logs, reference, "custom title")
    assert fig.get_suptitle() == "custom title"
    log = logs["conventional"]
    dx, dy = log["true_x_m"] - log["ref_x_m"], log["true_y_m"] - log["ref_y_m"]
    th = log["ref_theta_rad"]
    lateral = -np.sin(th) * dx + np.cos(th) * dy
    longitudinal = np.cos(th) * dx + np.sin(th) * dy
    np.testing.assert_allclose(the_line(axes_titled(fig, "(b)"), CONV).get_ydata(), 100 * lateral)
    np.testing.assert_allclose(
        the_line(axes_titled(fig, "(c)"), CONV).get_ydata(), 100 * longitudinal
    )
    assert "rad" in axes_titled(fig, "(d)").get_ylabel()
    default = plots.field_figure(logs, reference)
    assert "field-50kg" in default.get_suptitle() and "50 kg" in default.get_suptitle()


def test_reference_panels(paper):
    setup, _ = paper
    fig = plots.reference_figure(setup)
    assert "paper-sim" in fig.get_suptitle()
    ref = setup.reference
    roll = [
        line for ax in fig.axes for line in ax.get_lines() if line.get_label().startswith("Roll")
    ]
    pitch = [
        line for ax in fig.axes for line in ax.get_lines() if line.get_label().startswith("Pitch")
    ]
    assert len(roll) == 1 and len(pitch) == 1
    np.testing.assert_allclose(roll[0].get_ydata(), np.degrees(ref.roll_rad))
    np.testing.assert_allclose(pitch[0].get_ydata(), np.degrees(ref.pitch_rad))
    assert any(ax.name == "3d" for ax in fig.axes)


def test_payload_bars_match_the_table():
    fig = plots.payload_summary_figure(TABLE)
    ax = axes_titled(fig, "(a)")
    heights = {}
    for container in ax.containers:
        heights[container.get_label()] = [p.get_height() for p in container.patches]
    assert heights["Conventional NMPC"] == [2.0, 4.0, 6.0]
    imp = heights["Improved NMPC"]
    assert imp[:2] == [1.5, 3.0] and np.isnan(imp[2])  # missing entry: a gap, not a bar
    ax_b = axes_titled(fig, "(b)")
    assert "cm" in ax_b.get_ylabel() and "rad" in axes_titled(fig, "(c)").get_ylabel()
    # relative change labels: (1.5 - 2) / 2 = -25 %
    texts = [t.get_text() for t in ax.texts]
    assert texts.count("\u221225%") == 2 and len(texts) == 2


def test_built_in_controllers_differ_in_colour_and_the_ones_drawn_together_in_line_style():
    colours = list(plots.VARIANT_COLORS.values())
    assert len(set(colours)) == len(colours)
    assert not set(colours) & set(plots.common._EXTRA_COLORS)
    assert plots.variant_color("adaptive") != plots.variant_color("improved")
    # the paper's figures draw these three together: three line styles
    assert len({str(plots.variant_linestyle(v)) for v in ("conventional", "improved")}) == 2
    baselines = ("pure-pursuit", "stanley", "kanayama", "mppi")
    assert len({str(plots.variant_linestyle(v)) for v in baselines}) == 4
    assert plots.variant_linestyle("my-variant", 1) != plots.variant_linestyle("my-variant", 0)


def test_the_deviation_definitions_figure_is_written(tmp_path):
    fig = plots.deviation_definitions_figure()
    texts = [t.get_text() for t in fig.axes[0].texts]
    assert any(t.startswith("tracking") for t in texts) and any("lateral |e_y|" in t for t in texts)
    out = plots.plot_deviation_definitions(tmp_path / "dev.png")
    assert out.stat().st_size > 10_000
