import numpy as np
import pytest

from trackmpc.io.runlog import COLUMNS, RunLog
from trackmpc.reference import Reference
from trackmpc.sim.metrics import Stats, compute_metrics, deviations


def straight_log(lateral, longitudinal, heading=0.0, u=None):
    """A log along a straight reference y = 0 at 0.4 m/s with known offsets."""
    n = len(lateral)
    t = np.arange(n) * 0.1
    ref_x = 0.4 * t
    cols = {c: np.zeros(n) for c in COLUMNS}
    cols.update(
        t_s=t,
        ref_x_m=ref_x,
        ref_y_m=np.zeros(n),
        ref_theta_rad=np.zeros(n),
        ref_s_m=ref_x,
        true_x_m=ref_x + longitudinal,
        true_y_m=np.asarray(lateral, float),
        true_theta_rad=np.full(n, heading),
    )
    u = np.full((n, 2), 0.4) if u is None else u
    cols["cmd_v_sl_mps"], cols["cmd_v_sr_mps"] = u[:, 0], u[:, 1]
    cols["iterations"] = np.zeros(n, dtype=np.int64)
    cols["deadline_missed"] = np.zeros(n, dtype=bool)
    cols["status"] = np.array(["ok"] * n, dtype=object)
    cols["faults"] = np.array([""] * n, dtype=object)
    cols["solve_ms"] = np.linspace(0.1, 0.3, n)
    return RunLog(cols, {"max_speed_mps": 0.6, "max_increment_mps": 0.1, "end_reason": "completed"})


@pytest.fixture(scope="module")
def line():
    return Reference.from_waypoints([[-5.0, 0.0], [50.0, 0.0]], 0.4)


def test_known_lateral_and_longitudinal_offsets(line):
    lateral = np.array([0.05, -0.05, 0.10, 0.0])
    log = straight_log(lateral, longitudinal=np.array([0.2, -0.1, 0.0, 0.3]), heading=0.1)
    dev = deviations(log, line)
    np.testing.assert_allclose(dev.lateral_m, lateral, atol=1e-12)
    np.testing.assert_allclose(dev.longitudinal_m, [0.2, -0.1, 0.0, 0.3], atol=1e-12)
    np.testing.assert_allclose(dev.tracking_m, lateral, atol=1e-9)
    m = compute_metrics(log, line)
    assert m.lateral_cm.mean == pytest.approx(5.0)
    assert m.lateral_cm.max == pytest.approx(10.0)
    assert m.lateral_cm.std == pytest.approx(np.std([5, 5, 10, 0]))
    assert m.lateral_cm.rms == pytest.approx(np.sqrt(np.mean(np.array([5, 5, 10, 0]) ** 2)))
    assert m.longitudinal_cm.mean == pytest.approx(15.0)
    assert m.heading_rad.mean == pytest.approx(0.1)


def test_rotated_reference_frame():
    # A reference heading 90 deg (north): an error of +x is to the right (lateral -1)
    ref = Reference.from_waypoints([[0.0, -5.0], [0.0, 50.0]], 0.4)
    log = straight_log(np.zeros(3), np.zeros(3))
    log.columns["ref_x_m"][:] = 0.0
    log.columns["ref_y_m"][:] = [0.0, 0.04, 0.08]
    log.columns["ref_theta_rad"][:] = np.pi / 2
    log.columns["true_x_m"][:] = 0.3
    log.columns["true_y_m"][:] = [0.1, 0.04, 0.08]
    dev = deviations(log, ref)
    np.testing.assert_allclose(dev.lateral_m, [-0.3, -0.3, -0.3], atol=1e-12)
    np.testing.assert_allclose(dev.longitudinal_m, [0.1, 0.0, 0.0], atol=1e-12)


def test_heading_deviation_is_wrapped(line):
    log = straight_log(np.zeros(2), np.zeros(2), heading=2 * np.pi + 0.05)
    assert deviations(log, line).heading_rad == pytest.approx([0.05, 0.05])


def test_constraint_violations_slack_and_smoothness(line):
    u = np.array([[0.05, 0.05], [0.15, 0.15], [0.3, 0.2], [0.7, 0.2]])
    log = straight_log(np.zeros(4), np.zeros(4), u=u)
    m = compute_metrics(log, line)
    assert m.constraint_violations == 2  # 0.15 -> 0.3 (+0.15) and 0.3 -> 0.7 (and 0.7 > 0.6)
    assert m.smoothness_mps == pytest.approx(
        np.mean(np.abs(np.diff(np.vstack([[0, 0], u]), axis=0)))
    )
    assert m.slack_activations == 0 and m.deadline_misses == 0
    assert m.solve_ms["max"] == pytest.approx(0.3)


def test_stats_of_empty_or_nan():
    s = Stats.of(np.array([np.nan]))
    assert np.isnan(s.mean)


def test_measured_deviations_come_from_the_measurement_columns(line):
    """The GNSS reports the antenna 3 cm to the left and a float fix at step 2; true and
    measured deviations are computed separately; a dropout (NaN) is left out."""
    lateral = np.array([0.05, -0.05, 0.10, 0.0])
    log = straight_log(lateral, longitudinal=np.zeros(4), heading=0.02)
    cols = log.columns
    cols["meas_x_m"] = cols["true_x_m"].copy()
    cols["meas_y_m"] = cols["true_y_m"] + 0.03
    cols["meas_theta_rad"] = np.array([0.0, 0.01, -0.02, np.nan])
    cols["meas_x_m"][3] = np.nan
    cols["meas_y_m"][3] = np.nan
    cols["meas_fix_quality"] = np.array(
        ["rtk_fixed", "rtk_fixed", "rtk_float", "none"], dtype=object
    )
    meas = deviations(log, line, measured=True)
    np.testing.assert_allclose(meas.lateral_m[:3], lateral[:3] + 0.03, atol=1e-12)
    np.testing.assert_allclose(meas.tracking_m[:3], lateral[:3] + 0.03, atol=1e-9)
    assert np.isnan(meas.lateral_m[3]) and np.isnan(meas.tracking_m[3])
    m = compute_metrics(log, line)
    assert m.measured_lateral_cm.mean == pytest.approx(np.mean([8, 2, 13]))
    assert m.lateral_cm.mean == pytest.approx(5.0)  # the true ones are unchanged
    assert m.measured_heading_rad.mean == pytest.approx(0.01)
    assert m.heading_rad.mean == pytest.approx(0.02)
    assert m.rtk_fixed_fraction == pytest.approx(0.5)
    d = m.to_dict()
    assert {
        "measured_lateral_cm",
        "measured_heading_rad",
        "measured_tracking_cm",
        "measured_longitudinal_cm",
        "rtk_fixed_fraction",
    } <= set(d)


def test_the_start_transient_is_reported_apart_from_the_steady_state(line):
    # 5 s at 10 Hz: a 20 cm lateral error in the first second, 1 cm after it
    lateral = np.where(np.arange(50) < 10, 0.2, 0.01)
    log = straight_log(lateral, np.zeros(50))
    m = compute_metrics(log, line, transient_s=1.0)
    assert m.start_transient_s == 1.0
    assert m.start_transient.lateral_cm.max == pytest.approx(20.0)
    assert m.steady_state.lateral_cm.max == pytest.approx(1.0)
    assert m.lateral_cm.max == pytest.approx(20.0)  # the whole run, as before
    flat = m.to_dict()
    assert flat["steady_state"]["lateral_cm"]["mean"] == pytest.approx(1.0)


def test_the_transient_lasts_until_the_start_ramp_ends_plus_the_settling_time():
    from trackmpc.sim.metrics import START_SETTLE_S, start_transient_s

    ramped = Reference.from_waypoints([[0.0, 0.0], [20.0, 0.0]], 0.4)  # from rest at 0.5 m/s^2
    # v = a t reaches 0.4 m/s after 0.8 s and 0.16 m; the first sample at full speed is the one
    # at 0.2 m, 0.1 s later
    assert start_transient_s(ramped) == pytest.approx(0.9 + START_SETTLE_S, abs=0.02)
    flat = Reference.from_waypoints([[0.0, 0.0], [20.0, 0.0]], 0.4, start_at_rest=False)
    assert start_transient_s(flat, settle_s=1.5) == 1.5


def test_global_components_rotate_the_site_frame_into_the_global_one(line):
    """E = R(alpha) (p - p_ref): on a straight row along the site's x axis with the row at 30 deg
    in the global frame, an error (along, across) = (a, c) has E_x = a cos30 - c sin30 and
    E_y = a sin30 + c cos30 (closed form); at 0 deg the components are the site's."""
    along = np.array([0.2, -0.1, 0.0, 0.3])
    across = np.array([0.05, -0.05, 0.10, 0.0])
    log = straight_log(across, longitudinal=along)
    at_zero = deviations(log, line)
    np.testing.assert_allclose(at_zero.global_x_m, along, atol=1e-12)
    np.testing.assert_allclose(at_zero.global_y_m, across, atol=1e-12)
    a = np.radians(30.0)
    dev = deviations(log, line, azimuth_rad=a)
    np.testing.assert_allclose(dev.global_x_m, along * np.cos(a) - across * np.sin(a), atol=1e-12)
    np.testing.assert_allclose(dev.global_y_m, along * np.sin(a) + across * np.cos(a), atol=1e-12)
    # a rotation keeps the error's length
    np.testing.assert_allclose(
        dev.global_x_m**2 + dev.global_y_m**2, along**2 + across**2, atol=1e-12
    )
    # a quarter turn swaps the components (E_x = -across, E_y = along)
    quarter = deviations(log, line, azimuth_rad=0.5 * np.pi)
    np.testing.assert_allclose(quarter.global_x_m, -across, atol=1e-12)
    np.testing.assert_allclose(quarter.global_y_m, along, atol=1e-12)
    # compute_metrics takes the azimuth from the run's metadata (deg); none = the global frame
    assert compute_metrics(log, line).global_y_cm.mean == pytest.approx(5.0)
    log.metadata["site_azimuth_deg"] = 30.0
    m = compute_metrics(log, line)
    assert m.global_x_cm.mean == pytest.approx(100 * np.mean(np.abs(dev.global_x_m)))
    assert m.global_y_cm.mean == pytest.approx(100 * np.mean(np.abs(dev.global_y_m)))
    assert m.lateral_cm.mean == pytest.approx(5.0)  # the path-frame deviations do not move
    for bad in (float("nan"), "north", None, True):
        log.metadata["site_azimuth_deg"] = bad
        assert np.isnan(compute_metrics(log, line).global_y_cm.mean), bad


def test_turns_straights_and_rtk_float_are_reported_apart(line):
    """Steps where the reference's curvature is at least TURN_CURVATURE_PER_M are in a turn
    (the threshold itself counts as one), the others on the straights; the RTK-float part is
    the steps whose measured fix is float (a step without a fix is neither)."""
    from trackmpc.sim.metrics import TURN_CURVATURE_PER_M

    lateral = np.array([0.01, 0.03, 0.05, 0.02, 0.04, 0.06])
    log = straight_log(lateral, np.zeros(6))
    k = TURN_CURVATURE_PER_M
    log.columns["ref_curvature_per_m"] = np.array([0.0, k, -2 * k, 0.99 * k, -0.5, 0.0])
    log.columns["meas_fix_quality"] = np.array(
        ["rtk_fixed", "rtk_float", "rtk_float", "none", "rtk_fixed", "rtk_float"], dtype=object
    )
    m = compute_metrics(log, line, transient_s=0.0)
    assert m.turns.lateral_cm.mean == pytest.approx(np.mean([3.0, 5.0, 4.0]))
    assert m.straights.lateral_cm.mean == pytest.approx(np.mean([1.0, 2.0, 6.0]))
    assert m.rtk_float.lateral_cm.mean == pytest.approx(np.mean([3.0, 5.0, 6.0]))
    assert m.lateral_cm.mean == pytest.approx(100 * lateral.mean())
    flat = m.to_dict()
    assert flat["turns"]["lateral_cm"]["max"] == pytest.approx(5.0)
    straight = compute_metrics(straight_log(lateral, np.zeros(6)), line)
    assert np.isnan(straight.turns.lateral_cm.mean) and np.isnan(
        straight.rtk_float.heading_rad.mean
    )
