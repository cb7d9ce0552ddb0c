"""The dynamic plant's sub-step loop as one compiled CasADi function (``kernel: compiled``).

The same equations as :mod:`trackmpc.sim.track_contact` (stated in the docstring of
:mod:`trackmpc.sim.plant_dynamic`): the velocity and pose updates are that module's functions
(``implicit_velocity_update``, ``pose_update``, here on CasADi expressions) and the contact sums
are written a second time, per element, as a CasADi SX graph, so that the sub-steps between two
terrain reads are one call of C code.  The NumPy kernel stays the reference (and serves the
diagnostics of :meth:`~trackmpc.sim.plant_dynamic.DynamicPlant.contact_forces`).  The graph is
written in the heterogeneous form, element i of track s with its own c_i, tan(phi_i) and 1/K_i^2
(on homogeneous soil the soil's constants)::

    tau_i   = c_i + P_s shape_i tan(phi_i),    P_s = N_s / (b L)
    shape_i = 1 + kappa x_i  (|kappa| x_max <= 1),  or triangle(e)_i beyond the kern (mean 1)
    F_s     = -A sum_i g_i tau_i v_j,i,    g_i = (1 - exp(-j_i / K_i)) / |v_j,i|_eps

and the sums ``sum_i g_i tau_i (1, X_i, X_i^2)`` (``X_i = x_i - c1``) enter the 3x3 velocity
update and the pose update exactly as in the NumPy kernel.  Vehicle, soil and numerical
constants are inputs, so one compiled library (per elements per track, shear-displacement form
and chunk length) serves every payload, soil and vehicle.  A run is reproducible bit for bit
with either kernel, but not across the two (the floating-point sums are ordered differently).
"""

from __future__ import annotations

import functools
import math
from collections.abc import Callable

import casadi as ca
import numpy as np

from trackmpc.fastfn import FastFunction, JitMode, compile_function
from trackmpc.sim.track_contact import (
    MAX_ECCENTRICITY,
    ContactPlant,
    implicit_velocity_update,
    pose_update,
)

__all__ = ["make_compiled_advance"]

#: Scalar constants of the graph, in the order of the ``constants`` input.
CONSTANTS = (
    "m",
    "j_z",
    "c1",
    "c2",
    "hgt",
    "dm",
    "y_l",
    "y_r",
    "inv_gauge",
    "area",
    "a",
    "inv_x2_mean",
    "x_max",
    "e_max",
    "p_area",
    "f_r",
    "eps2",
    "eps_rr2",
    "v_min",
    "g",
)
#: State of the chunk function: x, y, theta, u, w, omega, torque_l, torque_r.
_N_STATE = 8


def _substep(
    state: list, beta: ca.SX, gam: ca.SX, vs: tuple, h: ca.SX, k: dict, el: dict, integrated: bool
) -> list:
    """One sub-step of the plant (the NumPy kernel's ``advance`` loop body), symbolically."""
    x_m, y_m, th, u, w, om, torque_l, torque_r = state
    vs_l, vs_r = vs
    cb, sb, cg, sg = ca.cos(beta), ca.sin(beta), ca.cos(gam), ca.sin(gam)
    gx = k["g"] * sb
    gy = -k["g"] * cb * sg
    weight = k["m"] * k["g"] * cb * cg
    s_l, s_r, sx_tot, sx2_tot, g_rl, g_rr = _contact(
        u, w, om, gx, gy, weight, vs_l, vs_r, k, el, integrated
    )
    y_l, y_r = k["y_l"], k["y_r"]
    body = (k["m"], k["dm"], k["j_z"], y_l, y_r)
    u, w, om = implicit_velocity_update(
        u, w, om, (s_l, s_r, sx_tot, sx2_tot, g_rl, g_rr), vs_l, vs_r, gx, gy, h, body
    )
    torque_l = torque_l - s_l * (u - om * y_l - vs_l)  # shear thrust of each track
    torque_r = torque_r - s_r * (u - om * y_r - vs_r)
    x_m, y_m, th = pose_update(
        x_m, y_m, th, u, w, om, (cb, sb, cg, sg), k["c1"], k["c2"], h, ca.cos, ca.sin
    )
    return [x_m, y_m, th, u, w, om, torque_l, torque_r]


def _shear_poly(q: ca.SX, b: ca.SX, cc: ca.SX, sg: ca.SX, a: ca.SX, integrated: bool) -> list:
    """Coefficients of (j v_e)^2 as a polynomial of degree 4 in x (NumPy kernel, make_kernels)."""
    s2 = sg * sg
    a2 = a * a
    if integrated:
        return [
            q * a2 + 0.5 * b * sg * a2 * a + 0.25 * cc * s2 * a2 * a2,
            -2.0 * q * a * sg - 0.5 * b * s2 * a2,
            q * s2 - 0.5 * b * sg * a - 0.5 * cc * s2 * a2,
            0.5 * b * s2,
            0.25 * cc * s2,
        ]
    return [
        q * a2,
        -2.0 * a * sg * q + b * a2,
        q * s2 - 2.0 * a * sg * b + cc * a2,
        b * s2 - 2.0 * a * sg * cc,
        cc * s2,
    ]


def _contact(u, w, om, gx, gy, weight, vs_l, vs_r, k: dict, el: dict, integrated: bool) -> tuple:
    """Conductance sums and rolling-resistance conductances (the NumPy kernel's ``contact``)."""
    x = el["x"]
    xx = x * x
    y_l, y_r, c1 = k["y_l"], k["y_r"], k["c1"]
    sx_l = u - om * y_l - vs_l
    sx_r = u - om * y_r - vs_r
    voy = w - om * c1
    v2 = voy * voy
    b = 2.0 * voy * om
    cc = om * om
    g_k = []  # -(1 - exp(-j/K)) / |v_j|_eps per element, left then right
    for sx, vs, inv_k2 in ((sx_l, vs_l, el["ik_l"]), (sx_r, vs_r, el["ik_r"])):
        v_e = ca.fmax(ca.fabs(vs), k["v_min"])
        sg, ik = vs / v_e, 1.0 / (v_e * v_e)
        q = sx * sx + v2
        c = _shear_poly(q, b, cc, sg, k["a"], integrated)
        jk2 = ik * inv_k2 * (c[0] + x * (c[1] + x * (c[2] + x * (c[3] + x * c[4]))))
        vj2 = q + k["eps2"] + b * x + cc * xx
        g_k.append(ca.expm1(-ca.sqrt(ca.fabs(jk2))) / ca.sqrt(ca.fabs(vj2)))
    big_x = x - c1
    vg_l = u - om * y_l
    vg_r = u - om * y_r
    rr_l = k["f_r"] / ca.sqrt(vg_l * vg_l + k["eps_rr2"])
    rr_r = k["f_r"] / ca.sqrt(vg_r * vg_r + k["eps_rr2"])
    m, hgt, a, e_max = k["m"], k["hgt"], k["a"], k["e_max"]
    fex = m * (gx + om * w)
    fey = m * (gy - om * u)
    n = x.shape[0]
    for it in (0, 1):  # steady-state load estimate, then one fixed-point pass on the forces
        n_l = 0.5 * weight + (hgt * fey + k["c2"] * weight) * k["inv_gauge"]
        n_l = ca.fmin(ca.fmax(n_l, 0.0), weight)
        n_r = weight - n_l
        ecc = ca.if_else(weight > 0.0, c1 + hgt * fex / weight, 0.0)
        kappa = ecc * k["inv_x2_mean"]
        ecc_c = ca.fmin(ca.fmax(ecc, -e_max), e_max)
        sign = ca.if_else(ecc_c >= 0.0, 1.0, -1.0)
        tri = ca.fmax(1.0 - (a - sign * x) / (3.0 * (a - ca.fabs(ecc_c))), 0.0)
        tri = tri * (n / ca.sum1(tri))
        shape = ca.if_else(ca.fabs(kappa) * k["x_max"] <= 1.0, 1.0 + kappa * x, tri)
        sums = []
        for g_i, n_s, c_i, t_i in (
            (g_k[0], n_l, el["c_l"], el["t_l"]),
            (g_k[1], n_r, el["c_r"], el["t_r"]),
        ):
            weighted = (-k["area"]) * g_i * (c_i + (k["p_area"] * n_s) * shape * t_i)
            sums.append(
                (ca.sum1(weighted), ca.dot(weighted, big_x), ca.dot(weighted, big_x * big_x))
            )
        (sum_l, sxl, sx2l), (sum_r, sxr, sx2r) = sums
        sx_tot = sxl + sxr
        sx2_tot = sx2l + sx2r
        g_rl = rr_l * n_l
        g_rr = rr_r * n_r
        if it == 0:  # d'Alembert force = -(ground forces at the current velocity)
            fex = sum_l * sx_l + sum_r * sx_r + g_rl * vg_l + g_rr * vg_r
            fey = (sum_l + sum_r) * w + sx_tot * om
    return sum_l, sum_r, sx_tot, sx2_tot, g_rl, g_rr


@functools.lru_cache(maxsize=8)
def _substep_function(n_elements: int, integrated: bool, jit: JitMode) -> ca.Function:
    """``substep(state, inputs, constants, elements) -> state``, compiled (SX, JIT).

    state = [x, y, theta, u, w, omega, torque_l, torque_r]; inputs = [beta, gamma, v_sl, v_sr,
    h]; constants in the order of :data:`CONSTANTS`; elements = [x (N), c_l, c_r, tan_l, tan_r,
    1/K_l^2, 1/K_r^2 (N each)].
    """
    n = n_elements
    st = ca.SX.sym("state", _N_STATE)
    inp = ca.SX.sym("inputs", 5)
    con = ca.SX.sym("constants", len(CONSTANTS))
    elm = ca.SX.sym("elements", 7 * n)
    k = {name: con[i] for i, name in enumerate(CONSTANTS)}
    names = ("x", "c_l", "c_r", "t_l", "t_r", "ik_l", "ik_r")
    el = {name: elm[i * n : (i + 1) * n] for i, name in enumerate(names)}
    state = _substep(
        [st[i] for i in range(_N_STATE)],
        inp[0],
        inp[1],
        (inp[2], inp[3]),
        inp[4],
        k,
        el,
        integrated,
    )
    fn = ca.Function(
        f"plant_substep_n{n}_{'int' if integrated else 'loc'}",
        [st, inp, con, elm],
        [ca.vertcat(*state)],
    )
    return compile_function(fn, jit)


@functools.lru_cache(maxsize=16)
def _chunk_function(n_elements: int, n_steps: int, integrated: bool, jit: JitMode) -> ca.Function:
    """``n_steps`` compiled sub-steps chained in one call (same inputs as the sub-step); shared
    by the plants of a process (each binds its own buffers: :class:`FastFunction` is not
    thread-safe, and a Dask worker may run several plants in threads)."""
    substep = _substep_function(n_elements, integrated, jit)
    st, inp = ca.MX.sym("state", _N_STATE), ca.MX.sym("inputs", 5)
    con, elm = ca.MX.sym("constants", len(CONSTANTS)), ca.MX.sym("elements", 7 * n_elements)
    state = st
    for _ in range(n_steps):
        state = substep(state, inp, con, elm)
    return ca.Function(f"plant_chunk_{n_steps}", [st, inp, con, elm], [state])


def make_compiled_advance(
    plant: ContactPlant, soil_at: Callable, jit: JitMode = JitMode.AUTO
) -> Callable:
    """The sub-step loop of ``plant`` with the signature of the NumPy kernel's ``advance``;
    ``soil_at`` is the soil look-up of the NumPy kernels
    (:func:`~trackmpc.sim.track_contact.make_kernels`).

    Between two terrain reads (every ``attitude_update_s``, and at the end of the step) the
    sub-steps run in one compiled call; the terrain and the soil field are read in Python
    exactly where the NumPy kernel reads them.
    """
    veh, cfg, soil = plant.vehicle, plant.config, plant.soil
    mp = plant.mass_properties
    m = float(mp.mass_kg)
    c1, c2, hgt = (float(v) for v in mp.cog_m)
    x = plant.element_x_m
    n = x.size
    length, width = float(veh.contact_length_m), float(veh.track_width_m)
    gauge = float(veh.track_gauge_m)
    values = {
        "m": m,
        "j_z": float(mp.yaw_inertia_kgm2),
        "c1": c1,
        "c2": c2,
        "hgt": hgt,
        "dm": float(cfg.rotational_mass_coefficient) * m,
        "y_l": 0.5 * gauge - c2,
        "y_r": -0.5 * gauge - c2,
        "inv_gauge": 1.0 / gauge,
        "area": width * length / n,
        "a": 0.5 * length,
        "inv_x2_mean": 1.0 / float(np.mean(x * x)),
        "x_max": float(x[0]),
        "e_max": MAX_ECCENTRICITY * length,
        "p_area": 1.0 / (width * length),
        "f_r": float(
            soil.rolling_resistance_coefficient
            if cfg.rolling_resistance_coefficient is None
            else cfg.rolling_resistance_coefficient
        ),
        "eps2": float(cfg.slip_velocity_regularisation_mps) ** 2,
        "eps_rr2": float(cfg.rolling_resistance_regularisation_mps) ** 2,
        "v_min": float(cfg.min_contact_speed_mps),
        "g": float(cfg.gravity_mps2),
    }
    constants = np.array([values[name] for name in CONSTANTS])
    integrated = cfg.shear_displacement.value == "integrated"
    homogeneous = np.concatenate(
        (
            x,
            np.full(2 * n, float(soil.cohesion_pa)),
            np.full(2 * n, math.tan(float(soil.friction_angle_rad))),
            np.full(2 * n, 1.0 / float(soil.shear_deformation_modulus_m) ** 2),
        )
    )
    resting_pose = plant.resting_pose
    het = plant.soil_field is not None
    cache: list = [None, None]  # the soil read last converted, its element vector
    chunks: dict[int, FastFunction] = {}  # this plant's buffers, by chunk length
    bound: dict[int, np.ndarray | None] = {}  # the element vector each chunk holds

    def elements_at(x_m: float, y_m: float, th: float) -> np.ndarray:
        if not het:
            return homogeneous
        read = soil_at(x_m, y_m, th)
        if read is not cache[0]:
            c_i, t_i, k_i = read[0], read[1], read[2]
            cache[0], cache[1] = (
                read,
                np.concatenate((x, c_i.ravel(), t_i.ravel(), (1.0 / (k_i * k_i)).ravel())),
            )
        return cache[1]

    def advance(x_m, y_m, z_m, th, beta, gam, u, w, om, vs_l, vs_r, h, n_sub, n_att):
        """Sub-step loop in compiled chunks (module docstring); returns the NumPy kernel's tuple."""
        state = [x_m, y_m, th, u, w, om, 0.0, 0.0]
        elements = elements_at(x_m, y_m, th)
        done = 0
        while done < n_sub:
            steps = min(n_att - done % n_att, n_sub - done)
            fn = chunks.get(steps)
            if fn is None:
                fn = chunks[steps] = FastFunction(_chunk_function(n, steps, integrated, jit))
                fn.set(2, constants)  # the plant's: bound once
                bound[steps] = None
            if bound[steps] is not elements:  # a new soil read (homogeneous: never after the first)
                fn.set(3, elements)
                bound[steps] = elements
            fn.set(0, state)
            fn.set(1, (beta, gam, vs_l, vs_r, h))
            fn.eval()
            state = fn.out(0).ravel().tolist()
            done += steps
            z_new, beta, gam = resting_pose(state[0], state[1], state[2])
            if done == n_sub:
                z_m = z_new
            elif het:
                elements = elements_at(state[0], state[1], state[2])
        x_m, y_m, th, u, w, om, torque_l, torque_r = state
        return x_m, y_m, z_m, th, beta, gam, u, w, om, torque_l, torque_r

    return advance
