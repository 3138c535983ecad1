#!/usr/bin/env python3
"""Cross-checks spindle-mechanics against established tools.

Runs `cargo run -p spindle-mechanics --release --example crosscheck_values`
(or reads its JSON from the file given as argv[1]) and recomputes, with
independent code:

- the planar arm's M, C, G (thesis App. A.2) by a sympy Lagrangian derivation;
- the natural frequencies (eq. 54) with scipy.linalg.eigh, the 2-DOF arm as
  the 3-DOF arm with joint 3 locked (so Table 15's formulas are checked too);
- forced-response amplitudes with scipy's DOP853 on the same protocol;
- the Viper s650 compliance and Mozzi axis (eq. 36-47) with a numpy DH model
  and a finite-difference Jacobian;
- the UR5e mass matrix from its URDF with pinocchio's CRBA.

Not part of the build. Usage (from the repository root):
    python3 bench/mechanics/crosscheck.py [values.json]
"""

import json
import math
import os
import subprocess
import sys

import numpy as np
import scipy.integrate
import scipy.linalg
import sympy as sp

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))


def rust_values():
    if len(sys.argv) > 1:
        with open(sys.argv[1]) as f:
            return json.load(f)
    env = dict(os.environ)
    env.setdefault("CARGO_TARGET_DIR", "/work/target-mechanics")
    out = subprocess.run(
        ["cargo", "run", "-q", "-p", "spindle-mechanics", "--release", "--example", "crosscheck_values"],
        cwd=ROOT, env=env, check=True, capture_output=True, text=True,
    ).stdout
    return json.loads(out)


def rel(a, b):
    a, b = np.asarray(a, float), np.asarray(b, float)
    return float(np.max(np.abs(a - b)) / max(np.max(np.abs(b)), 1e-300))


# ---------------------------------------------------------------- planar arm
m1, m2, m3 = 3.0, 2.0, 3.0
a1, a2, a3 = 0.5, 0.5, 0.4
k1, k2, k3 = 1e4, 1e4, 2.0
g = 9.81


def planar_model():
    q = sp.symbols("q1:4")
    qd = sp.symbols("qd1:4")
    th1, th2, th3 = q[0], q[0] + q[1], q[0] + q[1] + q[2]
    p1 = sp.Matrix([a1 * sp.cos(th1), a1 * sp.sin(th1)])
    p2 = p1 + sp.Matrix([a2 * sp.cos(th2), a2 * sp.sin(th2)])
    c1 = p1 / 2
    c2 = p1 + sp.Matrix([a2 / 2 * sp.cos(th2), a2 / 2 * sp.sin(th2)])
    c3 = p2  # l3 = 0
    ee = p2 + sp.Matrix([a3 * sp.cos(th3), a3 * sp.sin(th3)])
    inertia = [m1 * a1**2 / 12, m2 * a2**2 / 12, m3 * a3**2 / 12]
    coms, masses, omegas = [c1, c2, c3], [m1, m2, m3], [th1, th2, th3]
    qdv = sp.Matrix(qd)
    T = 0
    for c, m, th, i in zip(coms, masses, omegas, inertia):
        v = c.jacobian(q) * qdv
        w = sp.Matrix([th]).jacobian(q) * qdv
        T += sp.Rational(1, 2) * m * (v.T * v)[0] + sp.Rational(1, 2) * i * w[0] ** 2
    M = sp.hessian(T, qd)
    U = sum(m * g * c[1] for c, m in zip(coms, masses))
    G = sp.Matrix([sp.diff(U, qi) for qi in q])
    C = sp.zeros(3, 3)
    for kk in range(3):
        for j in range(3):
            C[kk, j] = sum(
                sp.Rational(1, 2) * (sp.diff(M[kk, j], q[i]) + sp.diff(M[kk, i], q[j]) - sp.diff(M[i, j], q[kk])) * qd[i]
                for i in range(3)
            )
    J = ee.jacobian(q)
    fM = sp.lambdify([q], M, "numpy")
    fC = sp.lambdify([q, qd], C, "numpy")
    fG = sp.lambdify([q], G, "numpy")
    fJ = sp.lambdify([q], J, "numpy")
    fE = sp.lambdify([q], ee, "numpy")
    fdG = sp.lambdify([q], G.jacobian(q), "numpy")
    return fM, fC, fG, fJ, fE, fdG


def natural_hz(M, K):
    w2 = scipy.linalg.eigh(K, M, eigvals_only=True)
    return np.sqrt(np.clip(w2, 0, None)) / (2 * math.pi)


def response(model, n, q0, f_hz, sweep):
    """Same protocol as spindle: linear periodic start, settle, 3 periods."""
    fM, fC, fG, fJ, fE, fdG = model
    full = lambda q: np.concatenate([q, np.zeros(3 - n)])
    M = lambda q: np.asarray(fM(full(q)), float)[:n, :n]
    C = lambda q, qd: np.asarray(fC(full(q), np.concatenate([qd, np.zeros(3 - n)])), float)[:n, :n]
    G = lambda q: np.asarray(fG(full(q)), float).ravel()[:n]
    J = lambda q: np.asarray(fJ(full(q)), float)[:, :n]
    E = lambda q: np.asarray(fE(full(q)), float).ravel()
    K = np.diag([k1, k2, k3][:n])
    M0 = M(q0)
    Kl = K + np.asarray(fdG(full(q0)), float)[:n, :n]
    w2, phi = scipy.linalg.eigh(Kl, M0)
    D = M0 @ phi @ np.diag(2 * sweep["damping_ratio"] * np.sqrt(w2)) @ phi.T @ M0
    ang = math.radians(sweep["force_angle_deg"])
    fvec = np.array([math.cos(ang), math.sin(ang)])
    w = 2 * math.pi * f_hz
    X = np.linalg.solve(Kl - w * w * M0 + 1j * w * D, J(q0).T @ fvec)
    y0 = np.concatenate([q0 + X.imag, w * X.real])
    G0 = G(q0)

    def rhs(t, y):
        q, qd = y[:n], y[n:]
        tau = J(q).T @ (fvec * math.sin(w * t)) - C(q, qd) @ qd - D @ qd - K @ (q - q0) - (G(q) - G0)
        return np.concatenate([qd, np.linalg.solve(M(q), tau)])

    period = 1.0 / f_hz
    settle = math.ceil(sweep["settle_s"] / period) * period
    window = sweep["window_periods"] * period
    t_eval = settle + np.arange(0, 64 * sweep["window_periods"] + 1) * period / 64
    sol = scipy.integrate.solve_ivp(rhs, (0, settle + window), y0, method="DOP853", rtol=1e-10, atol=1e-13, t_eval=t_eval)
    qs = sol.y[:n]
    amp = (qs.max(axis=1) - qs.min(axis=1)) / 2
    e0 = E(q0)
    ee = max(np.linalg.norm(E(qs[:, i]) - e0) for i in range(qs.shape[1]))
    return amp, ee


# --------------------------------------------------------------- Viper s650
VIPER_DH = [  # a [m], alpha [deg], d [m], theta offset [deg] (datasets/robots/viper_s650.toml)
    (0.075, -90, 0.335, 0),
    (0.270, 0, 0.0, 0),
    (0.090, -90, 0.0, -180),
    (0.0, 90, 0.295, 0),
    (0.0, -90, 0.0, 0),
    (0.0, 0, 0.080, -180),
]


def viper_flange(q):
    T = np.eye(4)
    for (a, alpha, d, off), qi in zip(VIPER_DH, q):
        th, al = qi + math.radians(off), math.radians(alpha)
        A = np.array([
            [math.cos(th), -math.sin(th) * math.cos(al), math.sin(th) * math.sin(al), a * math.cos(th)],
            [math.sin(th), math.cos(th) * math.cos(al), -math.cos(th) * math.sin(al), a * math.sin(th)],
            [0, math.sin(al), math.cos(al), d],
            [0, 0, 0, 1],
        ])
        T = T @ A
    return T


def viper_tool(q):
    return viper_flange(q) @ np.array([[1, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, 0.1], [0, 0, 0, 1]])


def rot_log(R):
    c = max(-1.0, min(1.0, (np.trace(R) - 1) / 2))
    th = math.acos(c)
    if th < 1e-12:
        return np.zeros(3)
    return th / (2 * math.sin(th)) * np.array([R[2, 1] - R[1, 2], R[0, 2] - R[2, 0], R[1, 0] - R[0, 1]])


def viper_check(v):
    q = np.array(v["q_rad"])
    T0 = viper_tool(q)
    h = 1e-7
    J = np.zeros((6, 6))
    for j in range(6):
        dq = np.zeros(6)
        dq[j] = h
        Tp, Tm = viper_tool(q + dq), viper_tool(q - dq)
        J[:3, j] = (Tp[:3, 3] - Tm[:3, 3]) / (2 * h)
        J[3:, j] = (rot_log(Tp[:3, :3] @ T0[:3, :3].T) - rot_log(Tm[:3, :3] @ T0[:3, :3].T)) / (2 * h)
    P = T0[:3, 3]
    F = np.array(v["force_n"])
    A = np.array(v["point_m"])
    wrench = np.concatenate([F, np.cross(A - P, F)])
    kinv = np.diag([1 / k for k in v["stiffness"]] + [0, 0, 0])
    dx = J @ kinv @ J.T @ wrench
    dP, rot = dx[:3], dx[3:]
    dA = dP + np.cross(rot, A - P)
    wn = np.linalg.norm(rot)
    direction = rot / wn
    point = A + np.cross(rot, dA) / wn**2  # eq. 43 about the application point
    return dA, rot, direction, point, float(direction @ dA)


def main():
    r = rust_values()
    lines = []
    out = lines.append
    pl = r["planar"]
    model = planar_model()
    fM, fC, fG = model[:3]
    q, qd = pl["q"], pl["qd"]
    out("## Planar arm (App. A.2), sympy Lagrangian vs spindle")
    out("")
    out(f"- M(q) at q = {q}: max relative difference {rel(pl['M'], np.asarray(fM(q), float)):.2e}")
    out(f"- C(q, qd) at qd = {qd}: max relative difference {rel(pl['C'], np.asarray(fC(q, qd), float)):.2e}")
    out(f"- G(q): max relative difference {rel(pl['G'], np.asarray(fG(q), float).ravel()):.2e}")
    out("")
    out("## Natural frequencies (eq. 54), scipy.linalg.eigh vs spindle [Hz]")
    out("")
    out("| arm | q2 | scipy | spindle | max rel. diff |")
    out("| --- | --- | --- | --- | --- |")
    K3 = np.diag([k1, k2, k3])
    for name, n, key in [("under-actuated", 3, "ua"), ("fully actuated (joint 3 locked)", 2, "fa")]:
        for q2deg in (0, 90):
            Mq = np.asarray(fM([0.0, math.radians(q2deg), 0.0]), float)[:n, :n]
            ref = natural_hz(Mq, K3[:n, :n])
            ours = pl[f"freq_{key}_q2_{q2deg}"]
            out(f"| {name} | {q2deg} deg | {np.round(ref, 4).tolist()} | {np.round(ours, 4).tolist()} | {rel(ours, ref):.1e} |")
    out(f"- passive mode estimate sqrt(k3/I3) = {math.sqrt(k3 / (m3 * a3**2 / 12)) / (2 * math.pi):.4f} Hz (eq. 62)")
    out("")
    out("## Forced response at q = 0 (F = sin(wt) along y), scipy DOP853 vs spindle Dopri5")
    out("")
    out("| arm | f [Hz] | joint amplitudes scipy [rad] | spindle ODE [rad] | spindle linear [rad] | max rel. diff ODE | EE scipy [m] | EE spindle [m] |")
    out("| --- | --- | --- | --- | --- | --- | --- | --- |")
    for row in r["responses"]:
        n = 3 if row["system"] == "underactuated" else 2
        amp, ee = response(model, n, np.zeros(n), row["freq_hz"], r["sweep"])
        fmt = lambda a: "[" + ", ".join(f"{x:.4e}" for x in a) + "]"
        out(
            f"| {row['system']} | {row['freq_hz']} | {fmt(amp)} | {fmt(row['ode'])} | {fmt(row['linear'])} | "
            f"{rel(row['ode'], amp):.1e} | {ee:.4e} | {row['ode_ee']:.4e} |"
        )
    out("")
    out("## Viper s650 compliance, Figure 66 set-up (numpy DH + finite-difference Jacobian vs spindle)")
    out("")
    v = r["viper_fig66"]
    dA, rot, direction, point, along = viper_check(v)
    ax = v["axis"]
    out(f"- dO_t: numpy {np.round(dA * 1e6, 4).tolist()} um, spindle {np.round(np.array(v['application_displacement_m']) * 1e6, 4).tolist()} um (max rel. diff {rel(v['application_displacement_m'], dA):.1e})")
    out(f"- rotation: max rel. diff {rel(v['rotation_rad'], rot):.1e}")
    out(f"- Mozzi direction: numpy {np.round(direction, 6).tolist()}, spindle {np.round(ax['direction'], 6).tolist()}")
    out(f"- Mozzi point (closest to the force's point): numpy {np.round(point, 6).tolist()} m, spindle {np.round(ax['point'], 6).tolist()} m")
    out(f"- translation along the axis: numpy {along:.6e} m, spindle {ax['translation_m']:.6e} m")
    out("")
    if r.get("ur5e"):
        import pinocchio as pin

        u = r["ur5e"]
        path = os.path.join(ROOT, "..", "shared", "datasets", "robots", "ur5e", "ur5e.urdf")
        pm = pin.buildModelFromUrdf(path)
        data = pm.createData()
        qq = np.array(u["q"])
        Mp = pin.crba(pm, data, qq)
        Mp = np.triu(Mp) + np.triu(Mp, 1).T
        ours = np.array(u["mass_matrix"])
        out("## UR5e mass matrix from URDF inertials: pinocchio CRBA vs spindle")
        out("")
        out(f"- pinocchio {pin.__version__}, q = {u['q']}: max abs. difference {np.max(np.abs(Mp - ours)):.2e} kg m^2 (max entry {np.max(np.abs(Mp)):.3f})")
        ref = natural_hz(Mp[:3, :3], np.diag(u["stiffness"]))
        out(f"- joints 1-3 compliant (k = {u['stiffness']} N m/rad): pinocchio-based {np.round(ref, 4).tolist()} Hz, spindle {np.round(u['freq_hz_joints_1_3'], 4).tolist()} Hz")
    print("\n".join(lines))


if __name__ == "__main__":
    main()
