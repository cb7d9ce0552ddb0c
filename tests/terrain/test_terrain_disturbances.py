"""The field terrains and the soil field: ISO 8608 roughness against its spectrum, ruts against
their closed-form cross profile, the soil scale field against its construction."""

from __future__ import annotations

import math

import numpy as np
import pytest

from trackmpc.errors import InvalidTerrainError
from trackmpc.model.vehicle import VehicleParams
from trackmpc.sim.soil import SoilVariation
from trackmpc.terrain import (
    Iso8608Terrain,
    RandomTerrain,
    RoughnessClass,
    RutTerrain,
    class_psd_m3,
    terrain_from_spec,
)


# ------------------------------------------------------------------ ISO 8608
def test_class_values_are_the_iso_geometric_means():
    assert class_psd_m3("A") == pytest.approx(16e-6)
    assert class_psd_m3(RoughnessClass.D) == pytest.approx(1024e-6)
    assert class_psd_m3("h") == pytest.approx(262144e-6)
    assert [class_psd_m3(c) / class_psd_m3("A") for c in "ABCDEFGH"] == [4**i for i in range(8)]


def _row_psd(terrain: Iso8608Terrain) -> tuple[np.ndarray, np.ndarray]:
    """One-sided periodogram of every grid row (the field is periodic: no window), averaged."""
    n = round(terrain.extent_m / terrain.resolution_m)
    h = terrain.extent_m / n
    nodes = terrain.centre_m[0] - 0.5 * terrain.extent_m + h * np.arange(n)
    gx, gy = np.meshgrid(nodes, nodes)
    z = terrain.height(gx, gy)  # the spline interpolates: node values exactly
    spectrum = np.abs(np.fft.rfft(z, axis=1)) ** 2
    psd = 2.0 * spectrum * h / n
    return np.fft.rfftfreq(n, d=h)[1:-1], psd[:, 1:-1].mean(axis=0)


@pytest.mark.parametrize("roughness_class", ["C", "E"])
def test_profiles_have_the_iso_8608_psd_within_15_percent(roughness_class):
    """G_d(n) = G_d(n0) (n0/n)^2 sqrt(1 - (n/n_max)^2) in log bins over 0.1-2 cycles/m, 3 seeds
    x 512 rows; the tolerance covers the sampling error of the averaged periodogram."""
    freqs, psd = None, []
    for seed in range(3):
        t = Iso8608Terrain(
            roughness_class=roughness_class, seed=seed, extent_m=51.2, resolution_m=0.1
        )
        freqs, p = _row_psd(t)
        psd.append(p)
    psd = np.mean(psd, axis=0)
    edges = np.geomspace(0.1, 2.0, 7)
    for lo, hi in zip(edges[:-1], edges[1:]):
        inside = (freqs >= lo) & (freqs < hi)
        measured = float(np.mean(psd[inside]))
        expected = float(np.mean(t.profile_psd(freqs[inside])))
        assert measured == pytest.approx(expected, rel=0.15), (lo, hi)


def test_explicit_psd_scales_the_field_and_the_band_is_checked():
    a = Iso8608Terrain(roughness_class="C", seed=4, extent_m=20.0)
    b = Iso8608Terrain(psd_n0_m3=4 * class_psd_m3("C"), seed=4, extent_m=20.0)
    x = np.linspace(-5, 5, 50)
    np.testing.assert_allclose(b.height(x, x), 2.0 * a.height(x, x), rtol=1e-12, atol=1e-15)
    with pytest.raises(InvalidTerrainError, match="max_frequency_cpm"):
        Iso8608Terrain(resolution_m=0.2)  # Nyquist 2.5 < 2.83 cycles/m
    with pytest.raises(InvalidTerrainError, match="roughness_class"):
        Iso8608Terrain(roughness_class="Z")


def test_iso_terrain_scalar_fit_equals_the_vectorised_one():
    t = terrain_from_spec("iso8608", roughness_class="d", seed=2, extent_m=30.0)
    v = VehicleParams()
    xs, ys, th = np.array([1.0, -3.0, 7.5]), np.array([0.5, 2.0, -4.0]), np.array([0.1, 2.0, -1.0])
    vec = np.array(t.resting_pose(xs, ys, th, v)).T
    for i in range(3):
        assert np.allclose(
            t.resting_pose(float(xs[i]), float(ys[i]), float(th[i]), v), vec[i], atol=1e-14
        )


def test_random_terrain_still_has_its_exact_standard_deviation():
    t = RandomTerrain(amplitude_m=0.05, correlation_length_m=1.5, seed=12, extent_m=30.0)
    n = round(30.0 / (1.5 / 4))
    nodes = -15.0 + 30.0 / n * np.arange(n)
    gx, gy = np.meshgrid(nodes, nodes)
    assert np.std(t.height(gx, gy)) == pytest.approx(0.05, rel=1e-9)


# ------------------------------------------------------------------ ruts
def test_rut_cross_profile_is_the_cosine_squared_trough():
    depth, width, gauge = 0.03, 0.3, 0.68
    r = RutTerrain(
        lines=[((0.0, 1.0), (10.0, 1.0))],
        depth_m=depth,
        width_m=width,
        gauge_m=gauge,
        depth_variation=0.0,
        taper_m=0.0,
        resolution_m=None,
    )
    d = np.linspace(-0.2, 0.2, 41)
    for side in (0.5, -0.5):
        z = r.height(np.full_like(d, 4.0), 1.0 + side * gauge + d)
        expected = np.where(np.abs(d) < width / 2, -depth * np.cos(np.pi * d / width) ** 2, 0.0)
        np.testing.assert_allclose(z, expected, atol=1e-15)
    assert r.height(4.0, 1.0) == 0.0  # between the grooves
    assert r.height(10.5, 1.0 + gauge / 2) == 0.0  # beyond the end
    x = np.array([2.0, 5.0])
    y = np.array([1.3, 0.7])
    gx, gy = r.gradient(x, y)
    e = 1e-7
    np.testing.assert_allclose(gy, (r.height(x, y + e) - r.height(x, y - e)) / (2 * e), atol=1e-7)
    np.testing.assert_allclose(gx, 0.0, atol=1e-12)


def test_rut_depth_varies_independently_along_each_groove():
    r = RutTerrain(
        lines=[((0.0, 0.0), (400.0, 0.0))],
        depth_m=0.03,
        depth_variation=0.3,
        correlation_length_m=2.0,
        taper_m=0.0,
        seed=5,
        resolution_m=None,
    )
    s = np.linspace(1.0, 399.0, 4000)
    left = -r.height(s, np.full_like(s, 0.34))
    right = -r.height(s, np.full_like(s, -0.34))
    assert np.mean(left) == pytest.approx(0.03, rel=0.1)
    assert np.std(left) / 0.03 == pytest.approx(0.3, rel=0.2)
    assert abs(np.corrcoef(left, right)[0, 1]) < 0.15
    # correlation ~ exp(-r^2 / (2 l^2)): at one correlation length ~ e^-0.5
    lag = round(2.0 / (s[1] - s[0]))
    rho = np.corrcoef(left[:-lag], left[lag:])[0, 1]
    assert rho == pytest.approx(math.exp(-0.5), abs=0.15)


def test_bent_polyline_grooves_have_no_gaps_and_the_raster_is_within_2_mm():
    xs = np.arange(0.0, 31.0)
    line = [(float(x), float(0.4 * math.sin(2 * math.pi * x / 30))) for x in xs]
    exact = RutTerrain(lines=[line], depth_variation=0.3, seed=3, resolution_m=None)
    raster = RutTerrain(lines=[line], depth_variation=0.3, seed=3)
    t = np.linspace(0.6, 29.4, 3000)
    yc = 0.4 * np.sin(2 * np.pi * t / 30)
    slope = 0.4 * 2 * np.pi / 30 * np.cos(2 * np.pi * t / 30)
    nx, ny = -slope / np.hypot(1, slope), 1 / np.hypot(1, slope)
    axis = exact.height(t + 0.34 * nx, yc + 0.34 * ny)  # on the left groove's axis
    assert np.all(axis < -0.005)
    rng = np.random.default_rng(0)
    px, py = rng.uniform(0, 30, 20000), rng.uniform(-0.8, 0.8, 20000)
    assert np.max(np.abs(raster.height(px, py) - exact.height(px, py))) < 0.002


def test_rut_spec_and_validation():
    r = terrain_from_spec("ruts", lines=[[[0, 0], [5, 0]]], depth_m="0.02")
    assert r.depth_m == 0.02 and r.resolution_m == 0.02
    with pytest.raises(InvalidTerrainError, match="RutTerrain.lines"):
        RutTerrain(lines=[((0.0, 0.0), (0.0, 0.0))])
    with pytest.raises(InvalidTerrainError, match="RutTerrain.lines"):
        RutTerrain(lines=[((0.0, 0.0),)])
    with pytest.raises(InvalidTerrainError, match="does not take"):
        terrain_from_spec("ruts", lines=[[[0, 0], [5, 0]]], depth=0.1)


def test_rut_scalar_fit_equals_the_vectorised_one():
    r = RutTerrain(lines=[((0.0, 0.05), (10.0, 0.05)), ((0.0, 4.0), (10.0, 4.0))], seed=1)
    v = VehicleParams()
    for x, y, th in ((5.0, 0.1, 0.02), (9.7, 3.9, 3.1), (-3.0, 0.0, 0.0)):
        vec = [float(a[0]) for a in r.resting_pose(np.array([x]), np.array([y]), np.array([th]), v)]
        assert np.allclose(r.resting_pose(x, y, th, v), vec, atol=1e-15)


# ------------------------------------------------------------------ soil field
def test_soil_field_nodes_are_lognormal_with_mean_one():
    """At the grid nodes ln f = sigma g - sigma^2/2 with g of exactly unit std: E[f] = 1."""
    v = SoilVariation(sigma=0.3, correlation_length_m=2.0, seed=9, extent_m=40.0)
    field = v.field()
    n = round(40.0 / 0.5)
    nodes = -20.0 + 0.5 * np.arange(n)
    gx, gy = np.meshgrid(nodes, nodes)
    log_f = np.log(field.scale(gx.ravel(), gy.ravel()))
    assert np.std(log_f) == pytest.approx(0.3, rel=1e-9)
    assert np.mean(log_f) == pytest.approx(-0.045, abs=1e-12)
    assert np.mean(np.exp(log_f)) == pytest.approx(1.0, abs=0.03)
    fc, ft, fk = field.factors(gx.ravel()[:10], gy.ravel()[:10])
    f = np.exp(log_f[:10])
    np.testing.assert_allclose(fc, f, rtol=1e-12)
    np.testing.assert_allclose(ft, f, rtol=1e-12)
    np.testing.assert_allclose(fk, 1.0 / f, rtol=1e-12)


def test_soil_variation_validation():
    assert not SoilVariation().active
    with pytest.raises(ValueError, match="SoilVariation.sigma"):
        SoilVariation(sigma=-0.1)
    with pytest.raises(ValueError, match="SoilVariation.extent_m"):
        SoilVariation(sigma=0.2, correlation_length_m=0.01, extent_m=1000.0)
