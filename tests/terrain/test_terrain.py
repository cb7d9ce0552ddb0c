"""Tests of trackmpc.terrain against closed forms (planes, quadratics) and finite differences."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from trackmpc._validate import constraint_of
from trackmpc.model.vehicle import VehicleParams
from trackmpc.terrain import (
    AttitudeMethod,
    CompositeTerrain,
    FlatTerrain,
    GridTerrain,
    InvalidTerrainError,
    PlaneTerrain,
    RandomTerrain,
    SinusoidComponent,
    SinusoidTerrain,
    Terrain,
    footprint_points,
    terrain_from_spec,
)

VEHICLE = VehicleParams()
METHODS = list(AttitudeMethod)
HEADINGS = np.array([0.0, 0.4, math.pi / 2, 2.5, -math.pi, -1.2, 7.0])


def rotation_zyx(theta: float, pitch: float, roll: float) -> np.ndarray:
    """R = Rz(theta) Ry(pitch) Rx(roll), written out independently of the module."""
    ct, st = math.cos(theta), math.sin(theta)
    cb, sb = math.cos(pitch), math.sin(pitch)
    cg, sg = math.cos(roll), math.sin(roll)
    rz = np.array([[ct, -st, 0], [st, ct, 0], [0, 0, 1]])
    ry = np.array([[cb, 0, sb], [0, 1, 0], [-sb, 0, cb]])
    rx = np.array([[1, 0, 0], [0, cg, -sg], [0, sg, cg]])
    return rz @ ry @ rx


class Paraboloid(Terrain):
    """z = c x^2 (test oracle for the footprint fit; see test_quadratic_fit_*)."""

    def __init__(self, c: float) -> None:
        self.c = c

    def height(self, x, y):
        x, y = np.broadcast_arrays(np.asarray(x, float), np.asarray(y, float))
        return self.c * x**2

    def gradient(self, x, y):
        x, y = np.broadcast_arrays(np.asarray(x, float), np.asarray(y, float))
        return 2 * self.c * x, np.zeros_like(y)


# ---------------------------------------------------------------- planes


def test_plane_height_and_gradient_closed_form():
    plane = PlaneTerrain(slope_x=0.12, slope_y=-0.07, height_m=1.5)
    rng = np.random.default_rng(1)
    x, y = rng.uniform(-50, 50, (2, 100))
    np.testing.assert_allclose(plane.height(x, y), 1.5 + 0.12 * x - 0.07 * y, rtol=0, atol=1e-12)
    gx, gy = plane.gradient(x, y)
    assert gx.shape == gy.shape == (100,)
    np.testing.assert_array_equal(gx, 0.12)
    np.testing.assert_array_equal(gy, -0.07)


@pytest.mark.parametrize("method", METHODS)
def test_uphill_heading_gives_negative_pitch(method):
    pitch, roll = PlaneTerrain(slope_x=0.2).attitude(3.0, -2.0, 0.0, VEHICLE, method)
    assert pitch == pytest.approx(-math.atan(0.2), abs=1e-12)
    assert roll == pytest.approx(0.0, abs=1e-12)
    # driving downhill: nose down, positive pitch
    pitch, _ = PlaneTerrain(slope_x=0.2).attitude(3.0, -2.0, math.pi, VEHICLE, method)
    assert pitch == pytest.approx(math.atan(0.2), abs=1e-12)


@pytest.mark.parametrize("method", METHODS)
def test_side_slope_rising_left_gives_positive_roll(method):
    pitch, roll = PlaneTerrain(slope_y=0.15).attitude(0.0, 0.0, 0.0, VEHICLE, method)
    assert roll == pytest.approx(math.atan(0.15), abs=1e-12)
    assert pitch == pytest.approx(0.0, abs=1e-12)
    # heading north on a slope rising to the east: the right side is up
    _, roll = PlaneTerrain(slope_x=0.15).attitude(0.0, 0.0, math.pi / 2, VEHICLE, method)
    assert roll == pytest.approx(-math.atan(0.15), abs=1e-12)


@pytest.mark.parametrize("method", METHODS)
def test_plane_attitude_general_heading_matches_rotation_oracle(method):
    sx, sy = 0.18, -0.11
    plane = PlaneTerrain(slope_x=sx, slope_y=sy, height_m=0.3)
    pitch, roll = plane.attitude(np.linspace(-5, 5, HEADINGS.size), 2.0, HEADINGS, VEHICLE, method)
    assert pitch.shape == roll.shape == HEADINGS.shape
    normal = np.array([-sx, -sy, 1.0]) / math.sqrt(1 + sx * sx + sy * sy)
    for theta, b, g in zip(HEADINGS, pitch, roll):
        r = rotation_zyx(theta, b, g)
        np.testing.assert_allclose(r[:, 2], normal, atol=1e-12)  # body z = ground normal
        assert math.atan2(r[1, 0], r[0, 0]) == pytest.approx(
            math.atan2(math.sin(theta), math.cos(theta)), abs=1e-12
        )  # yaw is the heading
    # and the closed form of the module docstring
    u = sx * np.cos(HEADINGS) + sy * np.sin(HEADINGS)
    w = -sx * np.sin(HEADINGS) + sy * np.cos(HEADINGS)
    np.testing.assert_allclose(pitch, -np.arctan(u), atol=1e-12)
    np.testing.assert_allclose(roll, np.arctan(w / np.sqrt(1 + u**2)), atol=1e-12)


@pytest.mark.parametrize("method", METHODS)
def test_ground_height_under_is_plane_height_at_centre(method):
    plane = PlaneTerrain(slope_x=0.1, slope_y=0.05, height_m=-0.4)
    x, y = np.array([0.0, 10.0, -3.0]), np.array([1.0, -2.0, 7.0])
    z = plane.ground_height_under(x, y, HEADINGS[:3], VEHICLE, method)
    np.testing.assert_allclose(z, plane.height(x, y), atol=1e-12)
    z2, pitch, roll = plane.resting_pose(x, y, HEADINGS[:3], VEHICLE, method)
    np.testing.assert_allclose(z2, z, atol=0)
    np.testing.assert_allclose((pitch, roll), plane.attitude(x, y, HEADINGS[:3], VEHICLE, method))


def test_flat_terrain_is_zero_everywhere():
    flat = FlatTerrain()
    x = np.linspace(-3, 3, 7)
    np.testing.assert_array_equal(flat.height(x, 2.0), np.zeros(7))
    gx, gy = flat.gradient(x, x)
    np.testing.assert_array_equal(gx, 0.0)
    np.testing.assert_array_equal(gy, 0.0)
    pitch, roll = flat.attitude(x, x, x, VEHICLE)
    np.testing.assert_array_equal(pitch, 0.0)
    np.testing.assert_array_equal(roll, 0.0)
    assert float(flat.height(1.0, 2.0)) == 0.0


# ---------------------------------------------------------------- footprint fit, non-planar


def test_footprint_points_layout():
    corners = footprint_points(VEHICLE, "corners")
    assert corners.shape == (8, 2)
    np.testing.assert_allclose(np.sort(np.unique(corners[:, 0])), [-0.475, 0.475])
    np.testing.assert_allclose(
        np.sort(np.unique(corners[:, 1])),
        [-0.34 - 0.075, -0.34 + 0.075, 0.34 - 0.075, 0.34 + 0.075],
    )
    patch = footprint_points(VEHICLE, AttitudeMethod.PATCH_PLANE)
    assert patch.shape == (20, 2)
    assert np.all(np.abs(patch[:, 0]) < 0.475)
    assert np.all((np.abs(patch[:, 1]) > 0.34 - 0.075) & (np.abs(patch[:, 1]) < 0.34 + 0.075))


@pytest.mark.parametrize("method, mean_sq_over_l2", [("corners", 0.25), ("patch_plane", 0.08)])
def test_quadratic_fit_matches_symmetric_least_squares(method, mean_sq_over_l2):
    # On z = c x^2 with heading 0 the symmetric footprint gives slope 2 c x0 exactly, no roll,
    # and a centre height raised by c * mean(bx^2): (L/2)^2 for corners, 0.08 L^2 for the
    # 5-cell midpoint grid (offsets 0, +-0.2 L, +-0.4 L).
    c, x0 = 0.3, np.array([-1.0, 0.0, 2.0])
    z, pitch, roll = Paraboloid(c).resting_pose(x0, 0.5, 0.0, VEHICLE, method)
    np.testing.assert_allclose(pitch, -np.arctan(2 * c * x0), atol=1e-12)
    np.testing.assert_allclose(roll, 0.0, atol=1e-12)
    L = VEHICLE.contact_length_m
    np.testing.assert_allclose(z, c * x0**2 + c * mean_sq_over_l2 * L**2, atol=1e-12)


def test_attitude_broadcasts_like_pointwise_calls():
    terrain = SinusoidTerrain(components=((0.1, 3.0, 5.0, 0.2), (0.05, math.inf, 2.0, 0.0)))
    rng = np.random.default_rng(4)
    x, y, th = rng.uniform(-10, 10, (3, 25))
    pitch, roll = terrain.attitude(x, y, th, VEHICLE)
    for k in range(25):
        b, g = terrain.attitude(float(x[k]), float(y[k]), float(th[k]), VEHICLE)
        assert (b, g) == pytest.approx((pitch[k], roll[k]), abs=1e-14)
    pitch2, _ = terrain.attitude(x[:, None], y[:, None], th[None, :4], VEHICLE)
    assert pitch2.shape == (25, 4)


# ---------------------------------------------------------------- sinusoids


def test_sinusoid_height_closed_form_and_inf_wavelength():
    terrain = SinusoidTerrain(components=[(0.2, 4.0, math.inf, 0.5)])
    x = np.linspace(0, 10, 11)
    np.testing.assert_allclose(terrain.height(x, 3.0), 0.2 * np.sin(2 * np.pi * x / 4 + 0.5))
    np.testing.assert_allclose(terrain.height(x, -8.0), terrain.height(x, 3.0))
    _, gy = terrain.gradient(x, 1.0)
    np.testing.assert_array_equal(gy, 0.0)


def test_sinusoid_gradient_matches_finite_differences():
    terrain = SinusoidTerrain(
        components=(
            (0.1, 3.0, 7.0, 0.3),
            {"amplitude_m": 0.04, "wavelength_x_m": 1.3, "phase_rad": -1.0},
            (0.02, math.inf, 0.9, 2.0),
        )
    )
    rng = np.random.default_rng(2)
    x, y = rng.uniform(-20, 20, (2, 200))
    h = 1e-6
    gx, gy = terrain.gradient(x, y)
    fd_x = (terrain.height(x + h, y) - terrain.height(x - h, y)) / (2 * h)
    fd_y = (terrain.height(x, y + h) - terrain.height(x, y - h)) / (2 * h)
    np.testing.assert_allclose(gx, fd_x, atol=1e-8)
    np.testing.assert_allclose(gy, fd_y, atol=1e-8)


# ---------------------------------------------------------------- random field


def _random(seed: int) -> RandomTerrain:
    return RandomTerrain(amplitude_m=0.08, correlation_length_m=2.0, seed=seed, extent_m=160.0)


def test_random_terrain_deterministic_per_seed():
    x, y = np.random.default_rng(0).uniform(-80, 80, (2, 500))
    a, b, c = _random(5), _random(5), _random(6)
    np.testing.assert_array_equal(a.height(x, y), b.height(x, y))
    assert np.max(np.abs(a.height(x, y) - c.height(x, y))) > 0.02


def test_random_terrain_statistics():
    terrain = _random(11)
    rng = np.random.default_rng(3)
    x, y = rng.uniform(-80, 80, (2, 20000))
    z = terrain.height(x, y)
    assert np.std(z) == pytest.approx(0.08, rel=0.05)
    assert abs(np.mean(z)) < 0.01
    # squared-exponential correlation exp(-r^2 / (2 l^2)) at lag l
    corr = np.mean(z * terrain.height(x + 2.0, y)) / np.var(z)
    assert corr == pytest.approx(math.exp(-0.5), abs=0.08)


def test_random_terrain_gradient_and_periodicity():
    terrain = _random(2)
    x, y = np.random.default_rng(8).uniform(-80, 80, (2, 300))
    h = 1e-4
    gx, gy = terrain.gradient(x, y)
    fd_x = (terrain.height(x + h, y) - terrain.height(x - h, y)) / (2 * h)
    fd_y = (terrain.height(x, y + h) - terrain.height(x, y - h)) / (2 * h)
    scale = np.max(np.abs(fd_x))
    np.testing.assert_allclose(gx, fd_x, atol=5e-3 * scale)
    np.testing.assert_allclose(gy, fd_y, atol=5e-3 * scale)
    np.testing.assert_allclose(terrain.height(x + 160.0, y), terrain.height(x, y), atol=1e-12)


# ---------------------------------------------------------------- grids


def _linear(x, y):
    return 1.0 + 0.3 * x - 0.2 * y


@pytest.mark.parametrize("suffix", [".csv", ".npy"])
def test_grid_bilinear_exact_on_linear_function_from_file(tmp_path, suffix):
    origin, (dx, dy) = (-2.0, 5.0), (0.5, 0.25)
    cols, rows = np.arange(9), np.arange(13)
    gx, gy = np.meshgrid(origin[0] + cols * dx, origin[1] + rows * dy)  # rows north, cols east
    heights = _linear(gx, gy)
    path = tmp_path / f"map{suffix}"
    if suffix == ".csv":
        np.savetxt(path, heights, delimiter=",")
    else:
        np.save(path, heights)
    grid = GridTerrain.from_file(path, origin_m=origin, spacing_m=(dx, dy))
    rng = np.random.default_rng(5)
    x = rng.uniform(origin[0], origin[0] + 8 * dx, 200)
    y = rng.uniform(origin[1], origin[1] + 12 * dy, 200)
    np.testing.assert_allclose(grid.height(x, y), _linear(x, y), atol=1e-9)
    gxs, gys = grid.gradient(x, y)
    np.testing.assert_allclose(gxs, 0.3, atol=1e-9)
    np.testing.assert_allclose(gys, -0.2, atol=1e-9)
    pitch, roll = grid.attitude(0.0, 6.5, 0.0, VEHICLE)
    assert pitch == pytest.approx(-math.atan(0.3), abs=1e-9)
    assert roll == pytest.approx(math.atan(-0.2 / math.hypot(1, 0.3)), abs=1e-9)


def test_grid_clamps_to_edge_outside():
    heights = np.array([[0.0, 1.0, 2.0], [10.0, 11.0, 12.0]])  # row 0 south, columns east
    grid = GridTerrain(heights, (0.0, 0.0), 1.0)
    assert grid.height(0.5, 0.0) == pytest.approx(0.5)
    assert grid.height(0.0, 1.0) == pytest.approx(10.0)
    assert grid.height(-5.0, -5.0) == pytest.approx(0.0)
    assert grid.height(50.0, 0.5) == pytest.approx(7.0)
    gx, gy = grid.gradient(50.0, 0.5)
    assert (gx, gy) == (0.0, pytest.approx(10.0))
    assert np.isnan(grid.height(np.nan, 0.0))


# ---------------------------------------------------------------- composite and factory


def test_composite_sums_parts():
    plane = PlaneTerrain(slope_x=0.1)
    wave = SinusoidTerrain(components=[(0.05, 2.0, math.inf, 0.0)])
    both = CompositeTerrain([plane, wave])
    x = np.linspace(0, 4, 9)
    np.testing.assert_allclose(both.height(x, 0.0), plane.height(x, 0.0) + wave.height(x, 0.0))
    np.testing.assert_allclose(both.gradient(x, 0.0)[0], 0.1 + wave.gradient(x, 0.0)[0])


def test_terrain_from_spec_builds_each_kind(tmp_path):
    np.save(tmp_path / "g.npy", np.zeros((3, 3)))
    flat = terrain_from_spec("flat")
    assert flat == FlatTerrain() and float(flat.height(3.0, -2.0)) == 0.0
    assert terrain_from_spec("plane", slope_x=0.1) == PlaneTerrain(slope_x=0.1)
    wave = terrain_from_spec("sinusoid", components=[[0.1, 2.0, "inf", 0.0]])
    assert isinstance(wave, SinusoidTerrain)
    # z = a sin(2 pi x / wx): a quarter wavelength is the crest, constant along y
    assert float(wave.height(0.5, 7.0)) == pytest.approx(0.1)
    rnd = terrain_from_spec(
        "random", amplitude_m=0.05, correlation_length_m=2.0, seed=1, extent_m=40.0
    )
    assert rnd == RandomTerrain(amplitude_m=0.05, correlation_length_m=2.0, seed=1, extent_m=40.0)
    grid = terrain_from_spec("grid", path=str(tmp_path / "g.npy"), spacing_m=0.5)
    assert grid.heights.shape == (3, 3)
    comp = terrain_from_spec(
        "composite",
        parts=[
            {"kind": "plane", "slope_y": 0.2},
            {"kind": "sinusoid", "components": [[0.1, 3.0, math.inf, 0.0]]},
        ],
    )
    assert comp.height(1.0, 2.0) == pytest.approx(0.4 + 0.1 * math.sin(2 * math.pi / 3))


@pytest.mark.parametrize(
    "make, words",
    [
        (lambda: PlaneTerrain(slope_x=math.nan), ["slope_x", "nan", "finite"]),
        (lambda: SinusoidTerrain(components=[(0.1, 0.0, 1.0, 0.0)]), ["wavelength_x_m", "> 0"]),
        (lambda: SinusoidTerrain(components=[]), ["components", "non-empty"]),
        (
            lambda: RandomTerrain(amplitude_m=0.1, correlation_length_m=0.0),
            ["correlation_length_m"],
        ),
        (
            lambda: RandomTerrain(amplitude_m=-0.1, correlation_length_m=1.0),
            ["amplitude_m", ">= 0"],
        ),
        (lambda: RandomTerrain(amplitude_m=0.1, correlation_length_m=1.0, seed=-3), ["seed"]),
        (
            lambda: RandomTerrain(amplitude_m=0.1, correlation_length_m=0.01, extent_m=1e4),
            ["nodes", "extent_m"],
        ),
        (lambda: GridTerrain(np.zeros((1, 5)), (0, 0), 1.0), ["heights", "(1, 5)", "2 rows"]),
        (lambda: GridTerrain(np.full((3, 3), np.inf), (0, 0), 1.0), ["heights", "finite"]),
        (lambda: GridTerrain(np.zeros((3, 3)), (0, 0), -1.0), ["spacing_m", "> 0"]),
        (lambda: GridTerrain(np.zeros((3, 3)), (0, "a"), 1.0), ["origin_m"]),
        (lambda: GridTerrain.from_file("map.tif", spacing_m=1.0), ["map.tif", ".csv", ".npy"]),
        (lambda: CompositeTerrain([]), ["parts"]),
        (
            lambda: terrain_from_spec("hills"),
            ["hills", "flat", "plane", "sinusoid", "random", "grid"],
        ),
        (lambda: terrain_from_spec("plane", slope=0.1), ["slope", "slope_x"]),
        (lambda: terrain_from_spec("random", amplitude_m=0.1), ["correlation_length_m"]),
        (lambda: terrain_from_spec("grid", spacing_m=1.0), ["path", "heights"]),
        (
            lambda: FlatTerrain().attitude(0, 0, 0, VEHICLE, "tripod"),
            ["tripod", "corners", "patch_plane"],
        ),
    ],
)
def test_invalid_inputs_are_rejected_with_named_fields(make, words):
    with pytest.raises(InvalidTerrainError) as info:
        make()
    assert isinstance(info.value, ValueError)
    for word in words:
        assert word in str(info.value)


_VALID_PARAMS = {
    PlaneTerrain: {},
    SinusoidComponent: {"amplitude_m": 0.1},
    SinusoidTerrain: {"components": [(0.1, 2.0, math.inf, 0.0)]},
    RandomTerrain: {"amplitude_m": 0.05, "correlation_length_m": 2.0, "extent_m": 20.0},
    GridTerrain: {"heights": np.zeros((2, 2)), "origin_m": (0.0, 0.0), "spacing_m": 1.0},
    CompositeTerrain: {"parts": (FlatTerrain(),)},
}


@pytest.mark.parametrize("cls", list(_VALID_PARAMS), ids=lambda c: c.__name__)
def test_every_declared_field_rejects_what_its_constraint_forbids(cls):
    checked = [f for f in dataclasses.fields(cls) if constraint_of(f) is not None]
    assert checked, "no declared constraints"
    for f in checked:
        constraint = constraint_of(f)
        cls(**{**_VALID_PARAMS[cls], f.name: constraint.valid_example()})
        for bad in constraint.invalid_examples():
            with pytest.raises(
                InvalidTerrainError,
                match=rf"^{cls.__name__}\.{f.name} = .+ is not allowed: it must ",
            ):
                cls(**{**_VALID_PARAMS[cls], f.name: bad})


def test_numbers_as_text_only_at_the_spec_edge():
    assert terrain_from_spec("plane", slope_x="0.1") == PlaneTerrain(slope_x=0.1)
    rnd = terrain_from_spec(
        "composite",
        parts=[
            {
                "kind": "random",
                "amplitude_m": "0.05",
                "correlation_length_m": "2",
                "extent_m": 20.0,
                "centre_m": ["1.5", -2.0],
            }
        ],
    ).parts[0]
    assert rnd == RandomTerrain(
        amplitude_m=0.05, correlation_length_m=2.0, extent_m=20.0, centre_m=(1.5, -2.0)
    )
    with pytest.raises(InvalidTerrainError, match=r"^PlaneTerrain\.slope_x = '0\.1' is not"):
        PlaneTerrain(slope_x="0.1")  # the constructors take numbers only
    with pytest.raises(InvalidTerrainError, match="slope_x"):
        terrain_from_spec("plane", slope_x="steep")


def test_errors_are_the_project_exception_family():
    from trackmpc import errors

    with pytest.raises(errors.InvalidParameterError):  # catchable as the family's base
        terrain_from_spec("plane", slope_x="steep")
    with pytest.raises(errors.InvalidParameterError):
        SinusoidComponent(amplitude_m=0.1, wavelength_y_m=-1.0)


def test_bad_csv_names_the_file(tmp_path):
    path = tmp_path / "broken.csv"
    path.write_text("1,2,3\n4,five,6\n")
    with pytest.raises(InvalidTerrainError, match="broken.csv"):
        GridTerrain.from_file(path, spacing_m=1.0)


# ---------------------------------------------------------------- scalar fast path


class WavyFlat(FlatTerrain):
    """A subclass overriding only ``height``: the scalar path must not use FlatTerrain's
    closed form (nor any leaner height evaluation of a parent)."""

    def height(self, x, y):
        x, y = np.broadcast_arrays(np.asarray(x, float), np.asarray(y, float))
        return _out_like(0.2 * np.sin(x) * np.cos(0.5 * y))


class OwnFit(SinusoidTerrain):
    """A subclass with its own plane fit: scalar poses must go through it too."""

    def footprint_plane(self, x, y, theta, vehicle, method=AttitudeMethod.PATCH_PLANE):
        a, u, w = super().footprint_plane(x, y, theta, vehicle, method)
        return a + 1.0, u, w


class PlaneByHeight(Terrain):
    """A plane known only through ``height``: its scalar poses take the generic footprint fit."""

    def __init__(self, plane: PlaneTerrain) -> None:
        self.plane = plane

    def height(self, x, y):
        return self.plane.height(x, y)

    def gradient(self, x, y):
        return self.plane.gradient(x, y)


class NoFastPath(FlatTerrain):
    """Zero height with its own (unchanged) plane fit: as a part of a CompositeTerrain it makes
    the composite fit the summed heights of its parts' footprint-height hooks."""

    def footprint_plane(self, x, y, theta, vehicle, method=AttitudeMethod.PATCH_PLANE):
        return super().footprint_plane(x, y, theta, vehicle, method)


def _out_like(a):
    return a[()]


def general_path(terrain, pose, method):
    """``resting_pose`` of a pose given as 0-d arrays: the vectorised footprint fit
    (``test_builtin_terrains_take_the_scalar_fast_path`` checks that it is)."""
    return terrain.resting_pose(*(np.asarray(v, dtype=float) for v in pose), VEHICLE, method)


def _fast_path_terrains():
    rng = np.random.default_rng(12)
    sinus = SinusoidTerrain(
        components=((0.1, 3.0, 5.0, 0.2), (0.05, math.inf, 2.0, 0.0), (0.03, 1.7, math.inf, -1.0))
    )
    grid = GridTerrain(rng.normal(0.0, 0.1, (41, 61)), (-15.0, -10.0), (0.5, 0.5))
    return {
        "flat": FlatTerrain(),
        "plane": PlaneTerrain(slope_x=0.12, slope_y=-0.07, height_m=1.5),
        "sinusoid": sinus,
        "random": RandomTerrain(
            amplitude_m=0.08, correlation_length_m=2.0, seed=3, extent_m=40.0, centre_m=(3.0, -4.0)
        ),
        "grid": grid,
        "grid_anisotropic": GridTerrain(rng.normal(0.0, 0.1, (7, 5)), (1.0, -2.0), (0.8, 0.3)),
        "grid_2x2": GridTerrain([[0.0, 1.0], [2.0, 0.5]], (0.0, 0.0), 1.0),
        "composite": CompositeTerrain((PlaneTerrain(slope_x=0.05), sinus, FlatTerrain(), grid)),
        "paraboloid": Paraboloid(0.3),
        "subclass_height": WavyFlat(),
        "subclass_fit": OwnFit(components=((0.1, 3.0, 5.0, 0.2),)),
        "composite_subclass": CompositeTerrain(
            (OwnFit(components=((0.1, 3.0, 5.0, 0.2),)), PlaneTerrain(slope_y=0.1))
        ),
    }


FAST_TERRAINS = _fast_path_terrains()


@pytest.mark.parametrize("method", METHODS)
@pytest.mark.parametrize("name", list(FAST_TERRAINS))
def test_scalar_fast_path_equals_vectorised_path(name, method):
    terrain = FAST_TERRAINS[name]
    rng = np.random.default_rng(sum(map(ord, name)))
    # poses inside and well outside the grids (clamping), headings beyond +-pi
    x, y = rng.uniform(-25, 25, (2, 120))
    theta = rng.uniform(-8, 8, 120)
    z, pitch, roll = terrain.resting_pose(x, y, theta, VEHICLE, method)  # vectorised path
    for k in range(len(x)):
        for args in (
            (float(x[k]), float(y[k]), float(theta[k])),
            (x[k], y[k], theta[k]),
        ):  # Python and NumPy float scalars
            fast = terrain.resting_pose(*args, VEHICLE, method)
            assert all(isinstance(v, np.float64) for v in fast)
            general = general_path(terrain, args, method)
            np.testing.assert_allclose(fast, general, rtol=0, atol=1e-12)
            np.testing.assert_allclose(fast, (z[k], pitch[k], roll[k]), rtol=0, atol=1e-12)
        assert terrain.attitude(float(x[k]), float(y[k]), float(theta[k]), VEHICLE, method) == (
            fast[1],
            fast[2],
        )
        assert (
            terrain.ground_height_under(float(x[k]), float(y[k]), float(theta[k]), VEHICLE, method)
            == fast[0]
        )


@pytest.mark.parametrize("name", list(FAST_TERRAINS))
def test_scalar_fast_path_on_grid_nodes_edges_and_integer_inputs(name):
    terrain = FAST_TERRAINS[name]
    poses = [
        (0, 0, 0),
        (1, 2, 3),
        (True, 0, 0),
        (-15.0, -10.0, 0.0),
        (15.0, 10.0, math.pi),
        (0.5, 0.25, -math.pi / 2),
        (1.0, 1.0, 0.0),
        (2.0, 0.0, math.pi / 4),
        (np.float64(3.5), 1, np.float64(-2.0)),
    ]
    for pose in poses:
        for method in METHODS:
            fast = terrain.resting_pose(*pose, VEHICLE, method)
            general = general_path(terrain, pose, method)
            np.testing.assert_allclose(fast, general, rtol=0, atol=1e-12)


@pytest.mark.parametrize("name", list(FAST_TERRAINS))
def test_non_finite_scalar_pose_keeps_general_path_results(name):
    terrain = FAST_TERRAINS[name]
    for pose in ((math.nan, 0.0, 0.0), (0.0, math.inf, 0.0), (1.0, 2.0, -math.inf)):
        with np.errstate(invalid="ignore"):
            fast = terrain.resting_pose(*pose, VEHICLE)
            general = general_path(terrain, pose, AttitudeMethod.PATCH_PLANE)
        np.testing.assert_array_equal(fast, general)  # NaN where the general path gives NaN


def test_fast_path_respects_subclass_overrides():
    x, y, th = 0.7, -1.3, 0.4
    z, pitch, _ = WavyFlat().resting_pose(x, y, th, VEHICLE)
    assert z != 0.0 and pitch != 0.0  # not FlatTerrain's closed form
    base = SinusoidTerrain(components=((0.1, 3.0, 5.0, 0.2),))
    own = OwnFit(components=((0.1, 3.0, 5.0, 0.2),))
    assert own.resting_pose(x, y, th, VEHICLE)[0] == pytest.approx(
        base.resting_pose(x, y, th, VEHICLE)[0] + 1.0, abs=1e-12
    )


def test_plane_closed_form_equals_generic_footprint_fit():
    plane = PlaneTerrain(slope_x=-0.21, slope_y=0.13, height_m=-2.0)
    generic = PlaneByHeight(plane)  # the same plane, without the closed form
    rng = np.random.default_rng(9)
    for x, y, th in rng.uniform(-60, 60, (200, 3)):
        for method in METHODS:
            pose = (float(x), float(y), float(th))
            closed = plane.resting_pose(*pose, VEHICLE, method)
            np.testing.assert_allclose(
                closed, generic.resting_pose(*pose, VEHICLE, method), rtol=0, atol=1e-12
            )
            a, u, w = plane.footprint_plane(*pose, VEHICLE, method)
            np.testing.assert_allclose(
                closed, (a, -math.atan(u), math.atan2(w, math.sqrt(1 + u * u))), rtol=0, atol=1e-12
            )


def test_scalar_path_caches_per_vehicle_geometry():
    terrain = FAST_TERRAINS["sinusoid"]
    other = VehicleParams(contact_length_m=1.4, track_gauge_m=0.9, track_width_m=0.3)
    for vehicle in (VEHICLE, other, VEHICLE, other):
        fast = terrain.resting_pose(1.2, -0.4, 0.9, vehicle, "corners")
        general = terrain.resting_pose(np.array([1.2]), -0.4, 0.9, vehicle, "corners")
        np.testing.assert_allclose(fast, np.ravel(general), rtol=0, atol=1e-12)
    with pytest.raises(InvalidTerrainError, match="corners, patch_plane"):
        terrain.resting_pose(0.0, 0.0, 0.0, VEHICLE, "CORNERS")


@pytest.mark.parametrize("name", ["flat", "plane", "sinusoid", "random", "grid", "composite"])
def test_builtin_terrains_take_the_scalar_fast_path(name, monkeypatch):
    terrain = FAST_TERRAINS[name]

    def vectorised_fit(*args, **kwargs):
        raise AssertionError("scalar pose went through the vectorised fit")

    monkeypatch.setattr(Terrain, "footprint_plane", vectorised_fit)
    terrain.resting_pose(1.0, 2.0, 0.3, VEHICLE)
    terrain.attitude(np.float64(1.0), 2, 0.3, VEHICLE, "corners")
    with pytest.raises(AssertionError):
        terrain.resting_pose(np.array([1.0]), 2.0, 0.3, VEHICLE)  # arrays: vectorised path
    with pytest.raises(AssertionError):
        general_path(terrain, (1.0, 2.0, 0.3), "corners")  # and so are 0-d arrays


@pytest.mark.parametrize("name", list(FAST_TERRAINS))
def test_footprint_height_hooks_equal_height(name):
    # Beside a part without a fast path, a composite fits the sum of its parts' footprint
    # heights on the scalar path and of their height() on the vectorised one.
    terrain = CompositeTerrain((FAST_TERRAINS[name], NoFastPath()))
    rng = np.random.default_rng(sum(map(ord, name)) + 1)
    x, y = rng.uniform(-30, 30, (2, 40))  # grids: inside, outside and across the edges
    theta = rng.uniform(-4, 4, 40)
    for method in METHODS:
        first = footprint_points(VEHICLE, method)[0]  # put it on corners and a node of the grids
        on_nodes = [
            (cx - first[0], cy - first[1], 0.0)
            for cx, cy in ((-15.0, -10.0), (15.0, 10.0), (0.0, 0.0))
        ]
        for pose in on_nodes + list(zip(x.tolist(), y.tolist(), theta.tolist())):
            np.testing.assert_allclose(
                terrain.resting_pose(*pose, VEHICLE, method),
                general_path(terrain, pose, method),
                rtol=0,
                atol=1e-12,
            )
