#!/usr/bin/env python3
"""Task T1 of OCP (11), formulated with CasADi and solved with Ipopt.

An optional, out-of-tree comparison for beam_handling (not part of cargo test
or CI). The problem is the paper's OCP (11) for T1 as tests/data/README.md
describes it (the independent CasADi reference optima); see README.md next to
this file.

Usage:
    python3 t1_casadi.py --lbfgs            # L-BFGS Hessian (as in the paper)
    python3 t1_casadi.py --exact            # CasADi's exact Hessian
    python3 t1_casadi.py --lbfgs --check    # also compare with the reference CSV

The timed region starts before the URDF is read and the symbolic problem is
built and ends when the solver returns; Python's and CasADi's import are
outside it. The last line printed is a machine-readable summary (RESULT ...).
"""

import argparse
import math
import os
import sys
import time
import xml.etree.ElementTree as ET

import casadi as ca
import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
URDF = os.path.join(HERE, "..", "..", "robots", "setup_descr_pend_fixed.urdf")
REFERENCE_CSV = os.path.join(HERE, "..", "..", "tests", "data", "T1_OCP_N44_classical.csv")

BASE_LINK = "panda_link0"
BEAM_LINK = "pendulum_rod"

# Problem data (reference README).
H = 0.01
N = 44
SUBSTEPS = 2
OMEGA_N, ZETA, LENGTH = 18.57, 0.005, 0.35
GRAVITY = np.array([0.0, 0.0, -9.81])
Q0 = np.array([-math.pi / 2, -math.pi / 6, 0.0, -2 * math.pi / 3, -math.pi / 2, math.pi / 2, math.pi / 4])
DELTA_P = np.array([-0.2, 0.0, 0.0])
DDQ_MAX = np.array([15.0, 7.5, 10.0, 12.5, 15.0, 20.0, 20.0]) - 0.01
DDDQ_MAX = 0.05 * np.array([7500.0, 3750.0, 5000.0, 6250.0, 7500.0, 10000.0, 10000.0])
DQ_MAX = np.array([2.175] * 4 + [2.61] * 3) - 0.01 - 0.02 * DDQ_MAX
W_Q, W_THETA, W_DQ, W_DTHETA = 0.01, 1.0, 1.0, 3.0
R_DIAG = np.array([1.0, 1.0, 1.0, 1.0, 5.0, 5.0, 5.0])
RHO = 20.0


# ---------------------------------------------------------------- kinematics
def _floats(text, default):
    return [float(v) for v in text.split()] if text is not None else list(default)


def read_chain(path, base, tip):
    """Joints from `base` to `tip`: list of (type, xyz, rpy, axis, (lower, upper))."""
    root = ET.parse(path).getroot()
    by_child = {}
    for j in root.findall("joint"):
        by_child[j.find("child").get("link")] = j
    chain = []
    link = tip
    while link != base:
        j = by_child[link]
        kind = j.get("type")
        if kind not in ("fixed", "revolute"):
            raise ValueError(f"joint {j.get('name')}: type {kind} not handled")
        o = j.find("origin")
        xyz = _floats(o.get("xyz") if o is not None else None, [0, 0, 0])
        rpy = _floats(o.get("rpy") if o is not None else None, [0, 0, 0])
        a = j.find("axis")
        axis = _floats(a.get("xyz") if a is not None else None, [1, 0, 0])
        lim = j.find("limit")
        limits = (float(lim.get("lower")), float(lim.get("upper"))) if kind == "revolute" else None
        chain.append((kind, np.array(xyz), np.array(rpy), np.array(axis), limits))
        link = j.find("parent").get("link")
    chain.reverse()
    return chain


def rpy_matrix(rpy):
    r, p, y = rpy
    cr, sr, cp, sp, cy, sy = math.cos(r), math.sin(r), math.cos(p), math.sin(p), math.cos(y), math.sin(y)
    rx = np.array([[1, 0, 0], [0, cr, -sr], [0, sr, cr]])
    ry = np.array([[cp, 0, sp], [0, 1, 0], [-sp, 0, cp]])
    rz = np.array([[cy, -sy, 0], [sy, cy, 0], [0, 0, 1]])
    return rz @ ry @ rx


def axis_rotation(axis, angle):
    """Rodrigues' formula, symbolic in `angle`, numeric unit `axis`."""
    k = axis / np.linalg.norm(axis)
    kx = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
    c, s = ca.cos(angle), ca.sin(angle)
    return ca.DM(np.eye(3)) + s * ca.DM(kx) + (1 - c) * ca.DM(kx @ kx)


def forward_kinematics(chain, q):
    """p_b(q), R_b(q) and the base-frame joint axes (one per revolute joint)."""
    rot = ca.SX(ca.DM(np.eye(3)))
    pos = ca.SX.zeros(3)
    axes = []
    i = 0
    for kind, xyz, rpy, axis, _ in chain:
        pos = pos + ca.mtimes(rot, ca.DM(xyz))
        rot = ca.mtimes(rot, ca.DM(rpy_matrix(rpy)))
        if kind == "revolute":
            axes.append(ca.mtimes(rot, ca.DM(axis / np.linalg.norm(axis))))
            rot = ca.mtimes(rot, axis_rotation(axis, q[i]))
            i += 1
    return pos, rot, ca.horzcat(*axes)


def frame_motion(chain, q, dq, ddq):
    """p_b, R_b, p̈_b (classical), ω_b, ω̇_b by a forward recursion over the
    chain (the velocity/acceleration pass of recursive Newton–Euler), all in
    base coordinates. A fixed or revolute joint moves the frame origin by the
    offset d = R·xyz: ṗ += ω×d, p̈ += ω̇×d + ω×(ω×d); a revolute joint about
    the base-frame axis z adds z q̇ to ω and z q̈ + ω×(z q̇) to ω̇."""
    rot = ca.SX(ca.DM(np.eye(3)))
    pos, vel, acc = ca.SX.zeros(3), ca.SX.zeros(3), ca.SX.zeros(3)
    omega, domega = ca.SX.zeros(3), ca.SX.zeros(3)
    i = 0
    for kind, xyz, rpy, axis, _ in chain:
        d = ca.mtimes(rot, ca.DM(xyz))
        pos = pos + d
        wd = ca.cross(omega, d)
        vel = vel + wd
        acc = acc + ca.cross(domega, d) + ca.cross(omega, wd)
        rot = ca.mtimes(rot, ca.DM(rpy_matrix(rpy)))
        if kind == "revolute":
            z = ca.mtimes(rot, ca.DM(axis / np.linalg.norm(axis)))
            zq = z * dq[i]
            domega = domega + z * ddq[i] + ca.cross(omega, zq)
            omega = omega + zq
            rot = ca.mtimes(rot, axis_rotation(axis, q[i]))
            i += 1
    return pos, rot, vel, acc, omega, domega


# ---------------------------------------------------------------- beam model
def theta_ddot(theta, dtheta, rot, acc, omega, domega):
    """Eq. (6): r = R_b R_z(θ) i, r' = dr/dθ; a is the classical p̈_b."""
    xb, yb, zb = rot[:, 0], rot[:, 1], rot[:, 2]
    c, s = ca.cos(theta), ca.sin(theta)
    r = c * xb + s * yb
    rp = -s * xb + c * yb
    d = ca.DM(GRAVITY) - acc
    return (-2 * ZETA * OMEGA_N * dtheta - OMEGA_N**2 * theta + ca.dot(rp, d) / LENGTH
            - ca.dot(zb, domega) - ca.dot(omega, r) * ca.dot(omega, rp))


def rest_angle(rot):
    """θ* with the frame at rest: −ω_n²θ + (1/l) r'(θ)ᵀ g = 0 (Newton from 0)."""
    gx = rot[:, 0] @ GRAVITY / LENGTH
    gy = rot[:, 1] @ GRAVITY / LENGTH
    th = 0.0
    for _ in range(100):
        f = -OMEGA_N**2 * th - gx * math.sin(th) + gy * math.cos(th)
        df = -OMEGA_N**2 - gx * math.cos(th) - gy * math.sin(th)
        step = f / df
        th -= step
        if abs(step) < 1e-16:
            break
    return th


def quintic(t, tf):
    tau = min(max(t / tf, 0.0), 1.0)
    s = tau**3 * (10 - 15 * tau + 6 * tau**2)
    ds = 30 * tau**2 * (1 - tau) ** 2 / tf
    dds = 60 * tau * (1 - tau) * (1 - 2 * tau) / tf**2
    return s, ds, dds


# ---------------------------------------------------------------- problem
def build_and_solve(hessian, verbose, print_level, urdf=URDF, tip=BEAM_LINK, expand=False,
                    kinematics="recursive", jit=False, threads=1):
    t_start = time.perf_counter()
    chain = read_chain(urdf, BASE_LINK, tip)
    n = sum(1 for c in chain if c[0] == "revolute")
    q_lo = np.array([c[4][0] for c in chain if c[0] == "revolute"])
    q_hi = np.array([c[4][1] for c in chain if c[0] == "revolute"])
    nx, nu = 2 * (n + 1), n

    # Symbolic kinematics of {b} to second order.
    q, dq, ddq = ca.SX.sym("q", n), ca.SX.sym("dq", n), ca.SX.sym("ddq", n)
    pos, rot, axes = forward_kinematics(chain, q)
    jp = ca.jacobian(pos, q)
    if kinematics == "ad":
        # Differentiate p_b(q) symbolically (larger expressions, same values).
        vel = ca.mtimes(jp, dq)
        acc = ca.mtimes(ca.jacobian(vel, q), dq) + ca.mtimes(jp, ddq)
        omega = ca.mtimes(axes, dq)
        domega = ca.mtimes(ca.jacobian(omega, q), dq) + ca.mtimes(axes, ddq)
    else:
        _, _, vel, acc, omega, domega = frame_motion(chain, q, dq, ddq)
    pose_fn = ca.Function("pose", [q], [pos, rot])
    # For the initial guess: J (6×n) and the bias J̇ q̇ of [p̈; ω̇].
    jac_fn = ca.Function("pose_jacobian", [q, dq], [ca.vertcat(jp, axes), ca.vertcat(vel, omega),
                                           ca.substitute(ca.vertcat(acc, domega), ddq, ca.SX.zeros(n))])

    # Setup dynamics ẋ = [q̇, θ̇, u, θ̈], x = [q, θ, q̇, θ̇], u = q̈.
    x, u = ca.SX.sym("x", nx), ca.SX.sym("u", nu)
    th, dth = ca.SX.sym("th"), ca.SX.sym("dth")
    thdd = theta_ddot(th, dth, rot, acc, omega, domega)
    thdd_fn = ca.Function("thdd", [q, dq, ddq, th, dth], [thdd])
    xq, xth, xdq, xdth = x[0:n], x[n], x[n + 1:2 * n + 1], x[2 * n + 1]
    xdot = ca.vertcat(xdq, xdth, u, thdd_fn(xq, xdq, u, xth, xdth))
    f = ca.Function("f", [x, u], [xdot])

    # One interval of h: RK4 with SUBSTEPS substeps (u held).
    hs = H / SUBSTEPS
    xk = x
    for _ in range(SUBSTEPS):
        k1 = f(xk, u)
        k2 = f(xk + hs / 2 * k1, u)
        k3 = f(xk + hs / 2 * k2, u)
        k4 = f(xk + hs * k3, u)
        xk = xk + hs / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    step = ca.Function("F", [x, u], [xk])

    # Rest states and targets.
    p0, r0 = (np.array(v) for v in pose_fn(Q0))
    p_f, r_f = p0.ravel() + DELTA_P, r0
    theta0 = rest_angle(r0)
    theta_f = rest_angle(r_f)
    x0 = np.concatenate([Q0, [theta0], np.zeros(n), [0.0]])

    # Decision variables, interleaved per stage: x_0 u_0 x_1 u_1 ... x_{N-1} u_{N-1} x_N.
    X = [ca.MX.sym(f"x{k}", nx) for k in range(N + 1)]
    U = [ca.MX.sym(f"u{k}", nu) for k in range(N)]
    w = []
    for k in range(N):
        w += [X[k], U[k]]
    w.append(X[N])
    w = ca.vertcat(*w)

    # Dynamics of all intervals at once.
    step_all = step.map(N, "thread", threads) if threads > 1 else step.map(N)
    x_next = step_all(ca.horzcat(*X[:N]), ca.horzcat(*U))

    qdiag = ca.DM(np.concatenate([[W_Q] * n, [W_THETA], [W_DQ] * n, [W_DTHETA]]))
    J = 0
    for k in range(N):
        dx = X[k] - ca.DM(x0)
        J += ca.dot(qdiag * dx, dx) + ca.dot(ca.DM(R_DIAG) * U[k], U[k])
        if k >= 1:
            du = U[k] - U[k - 1]
            J += RHO * ca.dot(du, du)

    g, lbg, ubg = [], [], []
    for k in range(N):
        g.append(x_next[:, k] - X[k + 1])
        lbg += [0.0] * nx
        ubg += [0.0] * nx
        if k >= 1:
            g.append(U[k] - U[k - 1])
            lbg += list(-H * DDDQ_MAX)
            ubg += list(H * DDDQ_MAX)
    p_n, r_n = pose_fn(X[N][0:n])
    e_o = 0
    for i in range(3):
        e_o += ca.cross(ca.DM(r_f[:, i]), r_n[:, i])
    g += [p_n - ca.DM(p_f), 0.5 * e_o]
    lbg += [0.0] * 6
    ubg += [0.0] * 6
    g = ca.vertcat(*g)

    inf = np.inf
    lbx, ubx = [], []
    for k in range(N + 1):
        if k == 0:
            lo = hi = x0
        elif k < N:
            lo = np.concatenate([q_lo, [-inf], -DQ_MAX, [-inf]])
            hi = np.concatenate([q_hi, [inf], DQ_MAX, [inf]])
        else:
            lo = np.concatenate([[-inf] * n, [theta_f], np.zeros(n), [0.0]])
            hi = np.concatenate([[inf] * n, [theta_f], np.zeros(n), [0.0]])
        lbx += list(lo)
        ubx += list(hi)
        if k < N:
            if k == 0 or k == N - 1:
                lbx += [0.0] * nu
                ubx += [0.0] * nu
            else:
                lbx += list(-DDQ_MAX)
                ubx += list(DDQ_MAX)

    # Initial guess: the quintic straight line p0 → p_f (orientation kept),
    # tracked at the acceleration level with the pseudo-inverse of J,
    # u = J⁺(a − J̇q̇) + (I − J⁺J)(−k_n q̇), and rolled out through F
    # (beam included), so the guess satisfies the dynamics rows.
    kp, kd, kn = 400.0, 40.0, 10.0
    tf = N * H
    xs = [x0.copy()]
    us = []
    for k in range(N):
        xk_num = xs[-1]
        qk, dqk = xk_num[0:n], xk_num[n + 1:2 * n + 1]
        jac, twist, bias = (np.array(v) for v in jac_fn(qk, dqk))
        twist, bias = twist.ravel(), bias.ravel()
        pk, rk = (np.array(v) for v in pose_fn(qk))
        s, ds, dds = quintic(k * H, tf)
        e_p = p0.ravel() + s * DELTA_P - pk.ravel()
        e_r = -0.5 * sum(np.cross(r0[:, i], rk[:, i]) for i in range(3))
        a = np.concatenate([dds * DELTA_P + kd * (ds * DELTA_P - twist[0:3]) + kp * e_p,
                            kd * (-twist[3:6]) + kp * e_r]) - bias
        jpinv = np.linalg.pinv(jac)
        uk = jpinv @ a + (np.eye(n) - jpinv @ jac) @ (-kn * dqk)
        us.append(uk)
        xs.append(np.array(step(xk_num, uk)).ravel())
    w0 = []
    for k in range(N):
        w0 += list(xs[k]) + list(us[k])
    w0 += list(xs[N])
    t_formulated = time.perf_counter()

    opts = {"ipopt.print_level": print_level, "print_time": verbose,
            "ipopt.max_iter": 3000, "ipopt.sb": "yes", "expand": expand}
    if jit:
        opts.update({"jit": True, "compiler": "shell",
                     "jit_options": {"flags": ["-O1"], "verbose": False}})
    if hessian == "lbfgs":
        opts["ipopt.hessian_approximation"] = "limited-memory"
    solver = ca.nlpsol("solver", "ipopt", {"x": w, "f": J, "g": g}, opts)
    t_built = time.perf_counter()
    sol = solver(x0=w0, lbx=lbx, ubx=ubx, lbg=lbg, ubg=ubg)
    t_solved = time.perf_counter()
    stats = solver.stats()

    wopt = np.array(sol["x"]).ravel()
    stride = nx + nu
    states = np.array([wopt[k * stride:k * stride + nx] for k in range(N + 1)])
    controls = np.array([wopt[k * stride + nx:k * stride + stride] for k in range(N)])
    gval = np.array(sol["g"]).ravel()
    viol = max(np.max(np.maximum(np.array(lbg) - gval, 0)), np.max(np.maximum(gval - np.array(ubg), 0)))
    return {
        "formulate_s": t_formulated - t_start,
        "build_s": t_built - t_formulated,
        "solve_s": t_solved - t_built,
        "total_s": t_solved - t_start,
        "status": stats["return_status"],
        "iterations": stats["iter_count"],
        "objective": float(sol["f"]),
        "max_violation": float(viol),
        "states": states,
        "controls": controls,
        "theta0": theta0,
        "n_var": w.shape[0],
        "n_con": g.shape[0],
    }


def compare_with_reference(res):
    ref = np.genfromtxt(REFERENCE_CSV, delimiter=",", names=True)
    cols = ref.dtype.names
    ref_states = np.array([[row[c] for c in cols[1:17]] for row in ref])
    ref_u = np.array([[row[c] for c in cols[17:24]] for row in ref])[:-1]
    ds = np.abs(res["states"] - ref_states)
    du = np.abs(res["controls"] - ref_u)
    print(f"  vs reference CSV: max |x - x_ref| = {ds.max():.3e} (q {ds[:, 0:7].max():.3e}, "
          f"theta {ds[:, 7].max():.3e}, dq {ds[:, 8:15].max():.3e}, dtheta {ds[:, 15].max():.3e}), "
          f"max |u - u_ref| = {du.max():.3e}")
    print(f"  theta0 = {res['theta0']:.17g} (CSV {ref_states[0, 7]:.17g})")
    return ds.max(), du.max()


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    grp = ap.add_mutually_exclusive_group()
    grp.add_argument("--lbfgs", action="store_true", help="L-BFGS Hessian (default)")
    grp.add_argument("--exact", action="store_true", help="CasADi's exact Hessian")
    ap.add_argument("--check", action="store_true", help="compare with the reference CSV")
    ap.add_argument("--urdf", default=URDF, help="URDF file (default: the authors' setup_descr_pend_fixed.urdf)")
    ap.add_argument("--tip", default=BEAM_LINK, help="beam frame link (default pendulum_rod)")
    ap.add_argument("--expand", action="store_true", help="expand the MX NLP to SX before solving")
    ap.add_argument("--kinematics", choices=["recursive", "ad"], default="recursive",
                    help="frame velocities/accelerations by forward recursion (default) or by AD of p_b(q)")
    ap.add_argument("--jit", action="store_true", help="JIT-compile the NLP functions with the system C compiler")
    ap.add_argument("--threads", type=int, default=1,
                    help="evaluate the N RK4 steps with CasADi's thread map on this many threads (default 1: serial)")
    ap.add_argument("--print-level", type=int, default=0, help="Ipopt print_level (default 0)")
    args = ap.parse_args()
    hessian = "exact" if args.exact else "lbfgs"
    res = build_and_solve(hessian, args.print_level > 0, args.print_level, args.urdf, args.tip, args.expand,
                          args.kinematics, args.jit, args.threads)
    print(f"T1 OCP (11) N={N} h={H} CasADi {ca.__version__} + Ipopt, hessian {hessian}, "
          f"{res['n_var']} variables, {res['n_con']} constraints")
    print(f"  status {res['status']} in {res['iterations']} iterations, objective {res['objective']:.12f}, "
          f"max violation {res['max_violation']:.2e}")
    print(f"  time formulate {res['formulate_s']:.3f} s, build {res['build_s']:.3f} s, "
          f"solve {res['solve_s']:.3f} s, total {res['total_s']:.3f} s")
    if args.check:
        compare_with_reference(res)
    print(f"RESULT hessian={hessian} status={res['status']} iter={res['iterations']} "
          f"objective={res['objective']:.12f} formulate_s={res['formulate_s']:.4f} "
          f"build_s={res['build_s']:.4f} solve_s={res['solve_s']:.4f} total_s={res['total_s']:.4f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
