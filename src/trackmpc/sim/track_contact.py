"""The track-soil contact evaluation and the sub-step loop of the dynamic plant, as closures.

:func:`make_kernels` builds them for one :class:`~trackmpc.sim.plant_dynamic.DynamicPlant`
(equations in that module's docstring).  Kept apart from the plant class because it is the
simulator's hot path (500 Hz inside a closed loop that must beat real time 50x): everything
scalar is a Python float bound in the closure, and a sub-step makes a handful of NumPy calls on
(4, N) / (2, N) arrays.

Heterogeneous soil (:class:`~trackmpc.sim.soil.SoilVariation`): the cohesion, friction and shear
deformation modulus of every element come from the soil field at the element's world position,
re-read with the terrain attitude (every ``attitude_update_s`` and at the start of every step;
the vehicle moves millimetres in between, the patches are metres across) at the pose rounded to
1 cm and 0.01 rad, so that steps at the same rounded pose share one read.  The shear stress
``tau_i = c_i + p_i tan(phi_i)`` then enters the force sums through two moment products (one
weighted by ``c_i``, one by ``tan(phi_i)``) instead of one, and ``(j/K_i)^2`` takes the
per-element ``1/K_i^2``.  With homogeneous soil the original single-product path runs.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any, Protocol

import numpy as np

__all__ = ["ContactPlant", "implicit_velocity_update", "make_kernels", "pose_update"]


class ContactPlant(Protocol):
    """What the kernels read from the plant that owns them (the dynamic plant): its parameters
    and its terrain and soil look-ups, fixed for the plant's life."""

    @property
    def vehicle(self) -> Any: ...  # VehicleParams
    @property
    def config(self) -> Any: ...  # DynamicPlantConfig
    @property
    def soil(self) -> Any: ...  # the plant's SoilParams
    @property
    def mass_properties(self) -> Any: ...  # MassProperties with the payload
    @property
    def element_x_m(self) -> np.ndarray: ...  # (N,) element positions along body x, m
    @property
    def soil_field(self) -> Any: ...  # the heterogeneous soil field, or None

    def resting_pose(self, x: float, y: float, theta: float) -> tuple[float, float, float]:
        """``(z, pitch, roll)`` of the vehicle resting on the terrain at ``(x, y, theta)``."""
        ...


#: Largest centre-of-pressure offset allowed in the triangular distribution (fraction of L).
MAX_ECCENTRICITY = 0.45
#: Resolution of the pose at which the soil field is read (m, rad; see ``soil_at``).
SOIL_POSE_QUANTUM_M = 0.01
SOIL_HEADING_QUANTUM_RAD = 0.01
#: Padding of the block coefficient rows of the heterogeneous contact (see ``soil_at``).
_ZEROS10 = [0.0] * 10
_ZEROS15 = [0.0] * 15


def world_velocity(
    theta: float, pitch: float, roll: float, v_x: float, v_y: float
) -> tuple[float, float]:
    """World-frame horizontal velocity of a body velocity ``(v_x, v_y)`` in the tilted body plane.

    The first two rows of ``Rz(theta) Ry(pitch) Rx(roll)`` applied to ``(v_x, v_y, 0)``: the same
    projection as the paper's Eq. 4 (``trackmpc.model.kinematics.pose_rate_expr``), for a body
    velocity that is not produced by an ICR model.
    """
    ct, st = math.cos(theta), math.sin(theta)
    cb, sb = math.cos(pitch), math.sin(pitch)
    cg, sg = math.cos(roll), math.sin(roll)
    return (
        ct * cb * v_x + (ct * sb * sg - st * cg) * v_y,
        st * cb * v_x + (st * sb * sg + ct * cg) * v_y,
    )


def implicit_velocity_update(
    u: Any,
    w: Any,
    om: Any,
    forces: tuple,
    vs_l: Any,
    vs_r: Any,
    gx: Any,
    gy: Any,
    h: Any,
    body: tuple,
) -> tuple[Any, Any, Any]:
    """One linearly implicit velocity update (plant_dynamic's docstring, "Integration").

    ``forces = (s_l, s_r, sx_tot, sx2_tot, g_rl, g_rr)``: the contact conductance sums of the
    two tracks, their first and second moments about the CoG and the rolling-resistance
    conductances, frozen over the sub-step; ``body = (m, delta m, J_z, y_l, y_r)``.  The 3x3
    system in (u, w, omega) is solved by elimination.  Plain arithmetic, so the same code
    serves Python floats (the NumPy kernel) and CasADi expressions (the compiled one).
    """
    s_l, s_r, sx_tot, sx2_tot, g_rl, g_rr = forces
    m, dm, j_z, y_l, y_r = body
    tl = s_l + g_rl
    tr = s_r + g_rr
    a11 = dm + h * (tl + tr)
    a22 = m + h * (s_l + s_r)  # rolling resistance acts along x only
    a13 = -h * (y_l * tl + y_r * tr)
    a23 = h * sx_tot
    a33 = j_z + h * (sx2_tot + y_l * y_l * tl + y_r * y_r * tr)
    r1 = dm * u + h * (s_l * vs_l + s_r * vs_r + m * (om * w + gx))
    r2 = m * w + h * m * (gy - om * u)
    r3 = j_z * om - h * (y_l * s_l * vs_l + y_r * s_r * vs_r)
    p1 = a13 / a11
    p2 = a23 / a22
    om = (r3 - p1 * r1 - p2 * r2) / (a33 - p1 * a13 - p2 * a23)
    u = (r1 - a13 * om) / a11
    w = (r2 - a23 * om) / a22
    return u, w, om


def pose_update(
    x_m: Any,
    y_m: Any,
    th: Any,
    u: Any,
    w: Any,
    om: Any,
    attitude_cs: tuple,
    c1: Any,
    c2: Any,
    h: Any,
    cos: Callable,
    sin: Callable,
) -> tuple[Any, Any, Any]:
    """Semi-implicit pose update with the new body velocity: :func:`world_velocity` of the
    centre's velocity ``(u + omega c2, w - omega c1)`` with the attitude's ``(cos beta, sin beta,
    cos gamma, sin gamma)`` kept; ``cos``/``sin`` of the kind (math or CasADi)."""
    cb, sb, cg, sg = attitude_cs
    ct, st = cos(th), sin(th)
    v_x, v_y = u + om * c2, w - om * c1
    x_m = x_m + h * (ct * cb * v_x + (ct * sb * sg - st * cg) * v_y)
    y_m = y_m + h * (st * cb * v_x + (st * sb * sg + ct * cg) * v_y)
    return x_m, y_m, th + h * om


def make_kernels(plant: ContactPlant) -> tuple[Callable, Callable, Callable, Callable]:
    """``(contact, path, advance, soil_at)`` of ``plant``: closures over its constants.

    Speed matters (the plant runs at 500 Hz inside a closed loop that must beat real time
    20x), so the inner loop uses closure-local constants, Python floats for everything
    scalar and a handful of NumPy calls on (4, N) / (2, N) arrays per sub-step.

    Shear displacement and slip speed as polynomials in x.  With ``l = (a - s x)/v_e``,
    ``q = s (a^2 - x^2)/(2 v_e)`` (a = L/2, s the blended sign of v_s) the squared
    displacement ``j^2 = (v_jx^2 + v_oy^2) l^2 + 2 v_oy omega l q + omega^2 q^2`` and the
    squared slip speed ``|v_j|^2 = v_jx^2 + v_oy^2 + 2 v_oy omega x + omega^2 x^2`` are
    polynomials of degree 4 and 2 in x whose coefficients are scalars of the state: one
    (4, 5) @ (5, N) product gives both for both tracks.
    """
    veh, cfg, soil = plant.vehicle, plant.config, plant.soil
    mp = plant.mass_properties
    m = float(mp.mass_kg)
    j_z = float(mp.yaw_inertia_kgm2)
    c1, c2, hgt = (float(v) for v in mp.cog_m)
    dm = float(cfg.rotational_mass_coefficient) * m
    x = plant.element_x_m
    n = x.size
    length = float(veh.contact_length_m)
    width = float(veh.track_width_m)
    gauge = float(veh.track_gauge_m)
    inv_gauge = 1.0 / gauge
    y_l = 0.5 * gauge - c2  # track lines relative to the CoG
    y_r = -0.5 * gauge - c2
    area = width * length / n
    a = 0.5 * length
    a2, a3, a4 = a * a, a**3, a**4
    x_max = float(x[0])
    inv_x2_mean = 1.0 / float(np.mean(x * x))  # exact discrete second moment
    e_max = MAX_ECCENTRICITY * length
    big_x = x - c1
    xpow = np.vstack([x**p for p in range(5)])  # (5, N)
    # Moment columns, scaled by -A (folds the element area and the sign of expm1):
    moments = (-area) * np.column_stack(
        (np.ones(n), x, big_x, x * big_x, big_x * big_x, x * big_x * big_x)
    )
    moments_general = np.ascontiguousarray(moments[:, [0, 2, 4]])
    cohesion = float(soil.cohesion_pa)
    tan_phi = math.tan(float(soil.friction_angle_rad))
    p_coef = tan_phi / (width * length)
    inv_k2 = 1.0 / float(soil.shear_deformation_modulus_m) ** 2
    f_r = float(
        soil.rolling_resistance_coefficient
        if cfg.rolling_resistance_coefficient is None
        else cfg.rolling_resistance_coefficient
    )
    eps2 = float(cfg.slip_velocity_regularisation_mps) ** 2
    eps_rr2 = float(cfg.rolling_resistance_regularisation_mps) ** 2
    v_min = float(cfg.min_contact_speed_mps)
    integrated = cfg.shear_displacement.value == "integrated"
    g = float(cfg.gravity_mps2)
    sqrt, sin, cos = math.sqrt, math.sin, math.cos
    np_dot, np_array, np_abs, np_sqrt = np.dot, np.array, np.abs, np.sqrt
    np_expm1, np_divide, np_negative = np.expm1, np.divide, np.negative
    resting_pose = plant.resting_pose
    body = (m, dm, j_z, y_l, y_r)
    soil_field = plant.soil_field
    het = soil_field is not None
    ik_scale = 1.0 if het else inv_k2  # heterogeneous: 1 / K_i^2 is applied per element
    p_area = 1.0 / (width * length)
    k_mod = float(soil.shear_deformation_modulus_m)
    # element positions in the body frame, left track then right (for the soil field)
    elem_bx = np.concatenate((x, x))
    elem_by = np.concatenate((np.full(n, 0.5 * gauge), np.full(n, -0.5 * gauge)))

    # Block layouts of the heterogeneous products (see soil_at): which per-element weight
    # multiplies each row of x_big and each column of m_big.
    xpow3 = np.vstack((xpow, xpow, xpow))  # (15, N)
    x_rows = np.repeat([0, 1, 2], 5)  # 1/K_l^2, 1/K_r^2, 1
    m_tile = np.zeros((2 * n, 24))
    for side in (0, 1):
        rows = slice(side * n, (side + 1) * n)
        m_tile[rows, 12 * side : 12 * side + 6] = moments
        m_tile[rows, 12 * side + 6 : 12 * side + 12] = moments
    m_cols = np.tile(np.repeat([0, 1], 6), 2)  # c_i, tan(phi_i) weights of the 24 columns
    ones_n = np.ones((1, n))
    exponents = (
        None
        if soil_field is None
        else np.array(
            [
                [soil_field.variation.cohesion_exponent],
                [soil_field.variation.friction_exponent],
                [soil_field.variation.shear_modulus_exponent],
            ]
        )
    )
    base = np.array([[cohesion], [tan_phi], [k_mod]])

    last: list[Any] = [None, None]  # the quantised pose of the last soil read, its result

    def soil_at(x_m: float, y_m: float, th: float) -> tuple[np.ndarray, ...] | None:
        """The soil under every element at a pose, None if homogeneous; else ``(c_i,
        tan(phi_i), K_i)`` (each (2, N)) and the two products of the sub-step folded with them:
        ``x_big`` (15, N) = (xpow / K_l^2, xpow / K_r^2, xpow), so that one (4, 15) @ (15, N)
        product gives ``(j/K_i)^2`` and ``|v_j|^2``, and the block matrix ``m_big`` (2N, 24)
        whose product with the flattened ``k`` gives the c- and tan(phi)-weighted moments of
        both tracks at once.

        The field is read at the pose rounded to ``SOIL_POSE_QUANTUM_M`` /
        ``SOIL_HEADING_QUANTUM_RAD`` (an element moves at most ~1 cm, against patches metres
        across), so consecutive steps share one read and the result stays a function of the
        pose alone."""
        if soil_field is None:  # homogeneous (het is False)
            return None
        key = (
            round(x_m / SOIL_POSE_QUANTUM_M),
            round(y_m / SOIL_POSE_QUANTUM_M),
            round(th / SOIL_HEADING_QUANTUM_RAD),
        )
        if key == last[0]:
            return last[1]
        x_q, y_q = key[0] * SOIL_POSE_QUANTUM_M, key[1] * SOIL_POSE_QUANTUM_M
        th_q = key[2] * SOIL_HEADING_QUANTUM_RAD
        ct, st = cos(th_q), sin(th_q)
        log_f = soil_field.log_scale(
            x_q + ct * elem_bx - st * elem_by, y_q + st * elem_bx + ct * elem_by
        )
        c_t_k = base * np.exp(exponents * log_f)  # (3, 2N): c_i, tan(phi_i), K_i
        c_i, t_i, k_i = c_t_k.reshape(3, 2, n)
        ik = np.vstack((1.0 / (k_i * k_i), ones_n))  # (3, N)
        x_big = xpow3 * ik[x_rows]
        m_big = m_tile * c_t_k[:2].T[:, m_cols]
        last[0], last[1] = key, (c_i, t_i, k_i, x_big, m_big)
        return last[1]

    def triangle(ecc: float) -> np.ndarray:
        """Pressure shape (mean 1): linear inside the kern, triangular beyond it."""
        ecc = min(max(ecc, -e_max), e_max)
        base = 3.0 * (a - abs(ecc))
        shape = np.maximum(1.0 - (a - math.copysign(1.0, ecc) * x) / base, 0.0)
        return shape * (n / np.sum(shape))

    def path(vs: float) -> tuple[float, float]:
        v_e = max(abs(vs), v_min)
        return vs / v_e, ik_scale / (v_e * v_e)  # blended sign, 1 / (v_e K)^2 (or 1 / v_e^2)

    def contact(u, w, om, gx, gy, weight, vs_l, vs_r, paths, detail=False, elements=None):
        """Conductance sums, rolling-resistance conductances and loads at (u, w, om).

        ``paths = (path(vs_l), path(vs_r))``, constant while the track speeds are held;
        ``elements = soil_at(...)`` on heterogeneous soil.
        """
        (s_l, ik_l), (s_r, ik_r) = paths
        sx_l = u - om * y_l - vs_l
        sx_r = u - om * y_r - vs_r
        voy = w - om * c1
        v2 = voy * voy
        q_l = sx_l * sx_l + v2  # |v_j|^2 = q + b x + c x^2
        q_r = sx_r * sx_r + v2
        b = 2.0 * voy * om
        cc = om * om
        rows = []
        for qq, sg, ik in ((q_l, s_l, ik_l), (q_r, s_r, ik_r)):
            s2 = sg * sg
            if integrated:
                rows += [
                    ik * (qq * a2 + 0.5 * b * sg * a3 + 0.25 * cc * s2 * a4),
                    ik * (-2.0 * qq * a * sg - 0.5 * b * s2 * a2),
                    ik * (qq * s2 - 0.5 * b * sg * a - 0.5 * cc * s2 * a2),
                    ik * (0.5 * b * s2),
                    ik * (0.25 * cc * s2),
                ]
            else:  # j^2 = |v_j|^2 l^2, l^2 v_e^2 = a^2 - 2 a s x + s^2 x^2
                rows += [
                    ik * (qq * a2),
                    ik * (-2.0 * a * sg * qq + b * a2),
                    ik * (qq * s2 - 2.0 * a * sg * b + cc * a2),
                    ik * (b * s2 - 2.0 * a * sg * cc),
                    ik * (cc * s2),
                ]
        if elements is None:
            coef = np_array(
                rows + [q_l + eps2, b, cc, 0.0, 0.0, q_r + eps2, b, cc, 0.0, 0.0]
            ).reshape(4, 5)
            r = np_dot(coef, xpow)  # rows: (j/K)^2 left, right; |v_j|^2 + eps^2 left, right
        else:  # the same rows against (xpow / K_l^2, xpow / K_r^2, xpow), see soil_at
            coef = np_array(
                rows[:5]
                + _ZEROS15
                + rows[5:]
                + _ZEROS15
                + [q_l + eps2, b, cc, 0.0, 0.0]
                + _ZEROS10
                + [q_r + eps2, b, cc, 0.0, 0.0]
            ).reshape(4, 15)
            r = np_dot(coef, elements[3])
        np_sqrt(np_abs(r, out=r), out=r)
        k = r[:2]
        if detail:
            j = k * (k_mod if elements is None else elements[2])
        np_negative(k, out=k)
        np_expm1(k, out=k)
        np_divide(k, r[2:], out=k)  # -(1 - exp(-j/K)) / |v_j|_eps, (2, N)

        # Loads: steady-state d'Alembert estimate, then one fixed-point pass on the forces.
        vg_l = u - om * y_l
        vg_r = u - om * y_r
        rr_l = f_r / sqrt(vg_l * vg_l + eps_rr2)
        rr_r = f_r / sqrt(vg_r * vg_r + eps_rr2)
        fex = m * (gx + om * w)
        fey = m * (gy - om * u)
        mom = None
        for it in (0, 1):
            n_l = 0.5 * weight + (hgt * fey + c2 * weight) * inv_gauge
            n_l = min(max(n_l, 0.0), weight)
            n_r = weight - n_l
            ecc = c1 + hgt * fex / weight if weight > 0.0 else 0.0
            kappa = ecc * inv_x2_mean
            pl = p_coef * n_l
            pr = p_coef * n_r
            if elements is not None and abs(kappa) * x_max <= 1.0:
                # heterogeneous soil, linear law: tau_i = c_i + P (1 + kappa x_i) tan(phi_i),
                # P = N_s / (b L); the 24 c- and tan(phi)-weighted moments, left then right
                if mom is None:
                    mom = np_dot(k.reshape(-1), elements[4]).tolist()
                (
                    c0,
                    _c1,
                    c2_,
                    _c3,
                    c4_,
                    _c5,
                    t0,
                    t1,
                    t2,
                    t3,
                    t4,
                    t5,
                    d0,
                    _d1,
                    d2_,
                    _d3,
                    d4_,
                    _d5,
                    e0,
                    e1,
                    e2,
                    e3,
                    e4,
                    e5,
                ) = mom
                pl = p_area * n_l
                pr = p_area * n_r
                ql = pl * kappa
                qr = pr * kappa
                sum_l = c0 + pl * t0 + ql * t1
                sum_r = d0 + pr * e0 + qr * e1
                sx_tot = c2_ + pl * t2 + ql * t3 + d2_ + pr * e2 + qr * e3
                sx2_tot = c4_ + pl * t4 + ql * t5 + d4_ + pr * e4 + qr * e5
                shape = None
            elif elements is not None:  # heterogeneous soil beyond the kern
                (sum_l, sum_r, sx_tot, sx2_tot), shape = _sums_triangular(
                    p_area * n_l, p_area * n_r, ecc, triangle, k, elements, moments_general
                )
            elif abs(kappa) * x_max <= 1.0:  # linear law, every pressure >= 0
                if mom is None:
                    mom = np_dot(k, moments).tolist()
                (a0, a1, a2_, a3_, a4_, a5), (b0, b1, b2, b3, b4, b5) = mom
                cl = cohesion + pl
                cr = cohesion + pr
                ql = pl * kappa
                qr = pr * kappa
                sum_l = cl * a0 + ql * a1
                sum_r = cr * b0 + qr * b1
                sx_tot = cl * a2_ + ql * a3_ + cr * b2 + qr * b3
                sx2_tot = cl * a4_ + ql * a5 + cr * b4 + qr * b5
                shape = None
            else:  # beyond the kern: triangular distribution
                shape = triangle(ecc)
                tau = cohesion + np_array([[pl], [pr]]) * shape
                (sum_l, sxl, sx2l), (sum_r, sxr, sx2r) = np_dot(k * tau, moments_general).tolist()
                sx_tot = sxl + sxr
                sx2_tot = sx2l + sx2r
            g_rl = rr_l * n_l
            g_rr = rr_r * n_r
            if it == 0:  # d'Alembert force = -(ground forces at the current velocity)
                fex = sum_l * sx_l + sum_r * sx_r + g_rl * vg_l + g_rr * vg_r
                fey = (sum_l + sum_r) * w + sx_tot * om
        out = (sum_l, sum_r, sx_tot, sx2_tot, g_rl, g_rr, n_l, n_r, sx_l, sx_r, vg_l, vg_r)
        if not detail:
            return out
        if shape is None:
            shape = 1.0 + kappa * x
        return out + (k.copy(), np.broadcast_to(shape, (2, n)).copy(), j)

    def advance(x_m, y_m, z_m, th, beta, gam, u, w, om, vs_l, vs_r, h, n_sub, n_att):
        """Sub-step loop: linearly implicit velocity update, semi-implicit pose update."""
        cb, sb, cg, sg = cos(beta), sin(beta), cos(gam), sin(gam)
        gx = g * sb
        gy = -g * cb * sg
        weight = m * g * cb * cg
        torque_l = torque_r = 0.0
        paths = (path(vs_l), path(vs_r))
        elements = soil_at(x_m, y_m, th)
        for step_k in range(n_sub):
            (s_l, s_r, sx_tot, sx2_tot, g_rl, g_rr, _nl, _nr, _sxl, _sxr, _vgl, _vgr) = contact(
                u, w, om, gx, gy, weight, vs_l, vs_r, paths, False, elements
            )
            u, w, om = implicit_velocity_update(
                u, w, om, (s_l, s_r, sx_tot, sx2_tot, g_rl, g_rr), vs_l, vs_r, gx, gy, h, body
            )
            torque_l -= s_l * (u - om * y_l - vs_l)  # shear thrust of each track
            torque_r -= s_r * (u - om * y_r - vs_r)
            x_m, y_m, th = pose_update(
                x_m, y_m, th, u, w, om, (cb, sb, cg, sg), c1, c2, h, cos, sin
            )
            last = step_k == n_sub - 1
            if last or (step_k + 1) % n_att == 0:
                z_new, beta, gam = resting_pose(x_m, y_m, th)
                if last:
                    z_m = z_new
                elif het:
                    elements = soil_at(x_m, y_m, th)
                cb, sb, cg, sg = cos(beta), sin(beta), cos(gam), sin(gam)
                gx = g * sb
                gy = -g * cb * sg
                weight = m * g * cb * cg
        return x_m, y_m, z_m, th, beta, gam, u, w, om, torque_l, torque_r

    return contact, path, advance, soil_at


def _sums_triangular(pl, pr, ecc, triangle, k, elements, moments_general):
    """Force sums on heterogeneous soil beyond the kern: the triangular pressure shape applied
    element by element, ``tau_i = c_i + P shape_i tan(phi_i)`` (P = N_s / (b L))."""
    shape = triangle(ecc)
    tau = elements[0] + np.array([[pl], [pr]]) * shape * elements[1]
    (sum_l, sxl, sx2l), (sum_r, sxr, sx2r) = np.dot(k * tau, moments_general).tolist()
    return (sum_l, sum_r, sxl + sxr, sx2l + sx2r), shape
