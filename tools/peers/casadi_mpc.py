#!/usr/bin/env python3
"""ecam's optimal control problem in CasADi, solved by IPOPT: the peer of `ecam bench peers`.

The problem is the one `Controller::step` (core/src/mpc/mod.rs) minimises:

    min_U  Σ_{k=1..N} [ E(z_k) + ρ·pen_obs(z_k) + ρ_road·pen_road(z_k) ] + w·Σ_k |(u_k − c)/s|²
    s.t.   z_{k+1} = z_k + f(z_k, u_k)·T   (explicit Euler, speed clamped at 0),
           u_min ≤ u_k ≤ u_max,

with the same models (unicycle, dynamic bicycle), the same closed-form line-charge energies
(core/src/charge, docs/maths.md) written as CasADi expressions, the same separating-axis
penetration depth for the collision penalty, and the same weights. It is transcribed by
multiple shooting (the states are variables, the Euler steps equality constraints), the usual
way to pose an NMPC for IPOPT; the optimum is the same as that of ecam's condensed problem.

Where the CasADi expressions differ from the Rust code (and why it does not matter):
  * Near-parallel segment pairs: ecam uses an exact "ε-form" for |tan ε| < 1e-2 when the corners
    are well separated and a quartic interpolation in the angle (nodes ±τ, ±2τ general form, 0
    parallel form, τ = 1e-3) for nearly collinear pairs. Here every pair with |tan ε| < 2τ takes
    the interpolation and every other pair the general (Grover-type) form. The general form's
    rounding error is ~2e-16/|sin ε| ≤ 1e-13 relative at |ε| ≥ 2e-3; the interpolation's error is
    far below that while the pair is not within a few mm of contact (the energy is analytic in
    the angle well beyond ±2τ). The energy test (tools/src/peers/peer.rs) bounds the difference.
  * Contact singularities (a corner exactly on a charge: +∞ in ecam) are not special-cased; they
    are measure-zero and IPOPT never evaluates them on the benchmark states.
  * Road structures: only infinite lines (`kind = "line"`) are implemented; the benchmark uses
    the scenarios on such roads (1, 3, 4, 8). Corners and polylines are rejected with an error.
  * The driver-zone penalty (`charges.driver_penalty`, off by default) is not implemented
    (rejected when non-zero).

Protocol: one JSON object per line on stdin, one JSON reply per line on stdout.
  {"cmd": "solve", "problem": {...}, "x0": [...], "obstacles": [[[x, y] × 4] × n_obs] × (N+1),
   "weights": [...], "warm": [[u0, u1] × N]}
      → {"plan", "objective", "iterations", "status", "success", "solve_time", "build_time"}
  {"cmd": "stage", "problem": {...}, "poses": [[X, Y, ψ], ...], "obstacles": [[[x, y] × 4] × n_obs],
   "weights": [...]}  → {"energy": [...], "penalty_obs": [...], "penalty_road": [...]}
`problem` = {"model": <serde of ecam's AnyModel>, "horizon", "dt", "rho", "rho_road",
"input_weight", "body": <EgoBody>, "charges": <ChargeParams>, "lines": [[ox, oy, dx, dy, sign]],
"n_obs", "ipopt": {optional IPOPT options}}.

Timing: `solve_time` is the wall time of the IPOPT call alone (`time.perf_counter` around
`solver(...)`), the problem graph (expressions, derivatives, solver object) being built once
per problem structure and cached (`build_time` reports that once).
"""

import json
import math
import os
import sys
import time

import casadi as ca

TAU = 1e-3  # ecam's INTERP_TAU: angle-interpolation step (rad)


# ------------------------------------------------------------------------------------------
# 2-D helpers on (x, y) tuples of CasADi SX
# ------------------------------------------------------------------------------------------


def sub(a, b):
    return (a[0] - b[0], a[1] - b[1])


def add(a, b):
    return (a[0] + b[0], a[1] + b[1])


def scl(a, s):
    return (a[0] * s, a[1] * s)


def dot(a, b):
    return a[0] * b[0] + a[1] * b[1]


def cross(a, b):
    return a[0] * b[1] - a[1] * b[0]


def norm(a):
    return ca.sqrt(a[0] * a[0] + a[1] * a[1])


def rot(v, alpha):
    s, c = math.sin(alpha), math.cos(alpha)
    return (c * v[0] - s * v[1], s * v[0] + c * v[1])


def sel(c, a, b):
    """if_else on 2-vectors."""
    return (ca.if_else(c, a[0], b[0]), ca.if_else(c, a[1], b[1]))


# ------------------------------------------------------------------------------------------
# Closed-form energies (core/src/charge), kernel 1/R, unit densities
# ------------------------------------------------------------------------------------------


def r_minus_x(r, x, y):
    """R − x without cancellation (util.rs `r_minus_x`)."""
    return ca.if_else(x <= 0.5 * r, r - x, y * y / (r + x))


def pot(ra, rb, u, h, l):
    """Point–segment potential ln((S+L)/(S−L)) from corner data (util.rs `pot`)."""
    s = ra + rb
    direct = s - l
    den = ca.if_else(direct >= l, direct, r_minus_x(ra, u, h) + r_minus_x(rb, l - u, h))
    return ca.log1p(2.0 * l / den)


def hv(h, v):
    """h·V with 0·∞ = 0."""
    return ca.if_else(h == 0, 0, h * v)


def log1p_div(w):
    """ln(1+w)/w, smooth through 0 (util.rs `log1p_div`)."""
    p = (((((w * (-1.0 / 6.0)) + 0.2) * w - 0.25) * w + 1.0 / 3.0) * w - 0.5) * w + 1.0
    return ca.if_else(ca.fabs(w) < 1e-3, p, ca.log1p(w) / w)


def point_segment(p, a, b):
    d = sub(b, a)
    l = norm(d)
    e = scl(d, 1.0 / l)
    ra = sub(p, a)
    rb = sub(p, b)
    return pot(norm(ra), norm(rb), dot(ra, e), cross(ra, e), l)


def point_line(p, o, d, d0):
    rho = ca.fabs(cross(d, sub(p, o)))
    return -2.0 * ca.log(rho / d0)


def ss_general(p1, p2, e1, l1, q1, q2, e2, l2, cr):
    """General Grover-type segment–segment closed form (segment.rs `ss_general`)."""
    r11 = sub(p1, q1)
    r12 = sub(p1, q2)
    r21 = sub(p2, q1)
    r22 = sub(p2, q2)
    d11, d12, d21, d22 = norm(r11), norm(r12), norm(r21), norm(r22)
    h1 = cross(r11, e2)
    h2 = cross(r21, e2)
    vp1 = pot(d11, d12, dot(r11, e2), h1, l2)
    vp2 = pot(d21, d22, dot(r21, e2), h2, l2)
    k1 = -cross(r11, e1)
    k2 = -cross(r12, e1)
    vq1 = pot(d11, d21, -dot(r11, e1), k1, l1)
    vq2 = pot(d12, d22, -dot(r12, e1), k2, l1)
    return (hv(h2, vp2) - hv(h1, vp1) - hv(k2, vq2) + hv(k1, vq1)) / cr


def ss_parallel(m, half, q1, e, l2):
    """Exactly parallel segments (segment.rs `ss_parallel`)."""
    r = sub(m, q1)
    xc = dot(r, e)
    h = ca.fabs(cross(r, e))
    x1 = xc - half
    x2 = xc + half
    overlap = ca.logic_and(x2 > 0, x1 < l2)
    h2 = h * h

    def g(u):
        a = ca.fabs(u)
        ru = ca.sqrt(u * u + h2)
        return ca.if_else(a == 0, -ru, a * ca.log(a + ru) - ru)

    u1, u2, u3, u4 = x2, x1 - l2, x1, x2 - l2
    v = g(u1) + g(u2) - g(u3) - g(u4)
    c = ca.fabs(u1) + ca.fabs(u2) - ca.fabs(u3) - ca.fabs(u4)
    return v - ca.if_else(overlap, c * ca.log(h), 0)


def lagrange5(x):
    xm2, xm1, xp1, xp2 = x - 2.0, x - 1.0, x + 1.0, x + 2.0
    return [
        x * xm1 * xp1 * xm2 * (1.0 / 24.0),
        x * xm1 * xp2 * xm2 * (-1.0 / 6.0),
        xm1 * xp1 * xm2 * xp2 * 0.25,
        x * xp1 * xp2 * xm2 * (-1.0 / 6.0),
        x * xm1 * xp1 * xp2 * (1.0 / 24.0),
    ]


def segment_segment(p1, p2, q1, q2):
    """Mutual energy of two unit-density segments (eq. FFEQ). Ego segment p1p2 (symbolic),
    other segment q1q2 (parameters)."""
    d1 = sub(p2, p1)
    l1 = norm(d1)
    e1 = scl(d1, 1.0 / l1)
    d2 = sub(q2, q1)
    l2 = norm(d2)
    e2 = scl(d2, 1.0 / l2)
    cr = cross(e1, e2)
    dt = dot(e1, e2)
    general = ss_general(p1, p2, e1, l1, q1, q2, e2, l2, cr)
    # near-parallel: orient Q along the ego (the energy is symmetric in Q1 <-> Q2), then
    # quartic interpolation in the relative angle (segment.rs `ss_interp`)
    fwd = dt >= 0
    oq1 = sel(fwd, q1, q2)
    oq2 = sel(fwd, q2, q1)
    oe2 = sel(fwd, e2, scl(e2, -1.0))
    ocr = ca.if_else(fwd, cr, -cr)
    odt = ca.if_else(fwd, dt, -dt)
    eps = ca.atan2(-ocr, odt)
    m = scl(add(p1, p2), 0.5)
    half = 0.5 * l1
    w = lagrange5(eps / TAU)
    acc = w[2] * ss_parallel(m, half, oq1, oe2, l2)
    for k, wk in [(-2.0, w[0]), (-1.0, w[1]), (1.0, w[3]), (2.0, w[4])]:
        dirk = rot(oe2, k * TAU)
        off = scl(dirk, half)
        acc += wk * ss_general(sub(m, off), add(m, off), dirk, l1, oq1, oq2, oe2, l2, cross(dirk, oe2))
    return ca.if_else(ca.fabs(cr) >= 2.0 * TAU * ca.fabs(dt), general, acc)


def mean_ln_abs(r1, r2):
    """Mean of ln|ρ| over a linear ρ from r1 to r2 (segment.rs `mean_ln_abs`)."""
    a1, a2 = ca.fabs(r1), ca.fabs(r2)
    big = ca.fmax(a1, a2)
    small = ca.fmin(a1, a2)
    one_side = ca.log(big) + log1p_div((big - small) / small) - 1.0

    def g(x):
        return ca.if_else(x == 0, 0, x * (ca.log(ca.fabs(x)) - 1.0))

    crossing = (g(r2) - g(r1)) / (r2 - r1)
    return ca.if_else(r1 * r2 > 0, one_side, crossing)


def segment_line(p1, p2, o, d, d0):
    l = norm(sub(p2, p1))
    r1 = cross(d, sub(p1, o))
    r2 = cross(d, sub(p2, o))
    return (mean_ln_abs(r1, r2) - math.log(d0)) * l * -2.0


def penetration(a, b):
    """SAT penetration depth of two convex polygons (obb.rs `penetration`)."""
    best = None
    for poly in (a, b):
        n = len(poly)
        for i in range(n):
            e = sub(poly[(i + 1) % n], poly[i])
            ln = norm(e)
            axis = (-e[1] / ln, e[0] / ln)
            pa = [dot(p, axis) for p in a]
            pb = [dot(p, axis) for p in b]
            ov = ca.fmin(ca.mmax(ca.vertcat(*pa)), ca.mmax(ca.vertcat(*pb))) - ca.fmax(
                ca.mmin(ca.vertcat(*pa)), ca.mmin(ca.vertcat(*pb))
            )
            best = ov if best is None else ca.fmin(best, ov)
    return best


# ------------------------------------------------------------------------------------------
# The stage: energy and penalties of the ego at a pose (scene/mod.rs `Scene::eval`)
# ------------------------------------------------------------------------------------------


def ego_corners(pose, body):
    x, y, psi = pose
    s, c = ca.sin(psi), ca.cos(psi)
    hl, hw = 0.5 * body["length"], 0.5 * body["width"]

    def w(lx, ly):
        return (x + c * lx - s * ly, y + s * lx + c * ly)

    return [w(hl, -hw), w(hl, hw), w(-hl, hw), w(-hl, -hw)], w(*body["driver_seat"])


def check_problem(pb):
    ch = pb["charges"]
    if ch.get("driver_penalty", 0.0) != 0.0:
        raise ValueError(f"problem.charges.driver_penalty = {ch['driver_penalty']}: only 0 is implemented")
    for i, ln in enumerate(pb["lines"]):
        if len(ln) != 5:
            raise ValueError(f"problem.lines[{i}] = {ln}: expected [ox, oy, dx, dy, sign]")


def stage_function(pb):
    """SX function (pose[3], corners[8·n_obs], weights[n_obs]) → (energy, pen_obs, pen_road)."""
    n_obs = pb["n_obs"]
    ch, body = pb["charges"], pb["body"]
    pose = ca.SX.sym("pose", 3)
    oc = ca.SX.sym("oc", 8 * n_obs)
    ow = ca.SX.sym("ow", max(n_obs, 1))
    ego, seat = ego_corners((pose[0], pose[1], pose[2]), body)
    q = ch["q_driver"]
    e = 0
    pen = 0
    for o in range(n_obs):
        obs = [(oc[8 * o + 2 * j], oc[8 * o + 2 * j + 1]) for j in range(4)]
        eo = 0
        for i in range(4):
            for j in range(4):
                eo += segment_segment(ego[i], ego[(i + 1) % 4], obs[j], obs[(j + 1) % 4])
        eo = eo * (ch["lambda_ego"] * ch["lambda_obstacle"])
        if q != 0.0:
            ep = 0
            for j in range(4):
                ep += point_segment(seat, obs[j], obs[(j + 1) % 4])
            eo += ep * (q * ch["lambda_obstacle"])
        e += eo * (ch["w_obstacle"] * ow[o])
        p = penetration(ego, obs)
        pen += ca.fmax(p, 0) ** 2
    er = 0
    pr = 0
    d0 = ch["d0_road"]
    for ox, oy, dx, dy, sign in pb["lines"]:
        o, d = (ox, oy), (dx, dy)
        es = 0
        for i in range(4):
            es += segment_line(ego[i], ego[(i + 1) % 4], o, d, d0)
        er += es * (ch["lambda_ego"] * ch["lambda_road"])
        if q != 0.0:
            er += point_line(seat, o, d, d0) * (q * ch["lambda_road"])
        depth = None
        for c in ego:
            dc = cross(d, sub(c, o)) * sign
            depth = dc if depth is None else ca.fmax(depth, dc)
        pr += ca.fmax(depth, 0) ** 2
    e += er * ch["w_road"]
    return ca.Function("stage", [pose, oc, ow], [e, pen, pr])


# ------------------------------------------------------------------------------------------
# Models (core/src/model): explicit Euler step with the speed clamped at 0
# ------------------------------------------------------------------------------------------


def model_info(m):
    if m["kind"] == "unicycle":
        lo = [-m["r_max"], m["a_min"]]
        hi = [m["r_max"], m["a_max"]]
        return 4, lo, hi
    if m["kind"] == "bicycle":
        p = m["params"]
        return 6, [p["fx_min"], -p["delta_max"]], [p["fx_max"], p["delta_max"]]
    raise ValueError(f"problem.model.kind = {m['kind']!r}: expected unicycle or bicycle")


def f_cont(m, z, u):
    if m["kind"] == "unicycle":
        return ca.vertcat(z[3] * ca.cos(z[2]), z[3] * ca.sin(z[2]), u[0], u[1])
    p = m["params"]
    psi, vu, vv, r = z[2], z[3], z[4], z[5]
    fx, delta = u[0], u[1]
    ue = ca.fmax(vu, p["u_floor"])
    fyf = p["cf"] * (delta - (vv + p["lf"] * r) / ue)
    fyr = p["cr"] * (-(vv - p["lr"] * r) / ue)
    s, c = ca.sin(psi), ca.cos(psi)
    return ca.vertcat(
        vu * c - vv * s,
        vv * c + vu * s,
        r,
        vv * r + fx / p["m"],
        -vu * r + (fyf + fyr) / p["m"],
        (p["lf"] * fyf - p["lr"] * fyr) / p["iz"],
    )


def euler_function(m, nx, dt):
    z = ca.SX.sym("z", nx)
    u = ca.SX.sym("u", 2)
    zn = z + dt * f_cont(m, z, u)
    zn = ca.vertcat(zn[:3], ca.fmax(zn[3], 0), zn[4:])
    return ca.Function("euler", [z, u], [zn])


def rollout(m, dt, x0, plan):
    """Numeric Euler rollout (the same recursion as the constraints)."""
    nx, _, _ = model_info(m)
    F = euler_function(m, nx, dt)
    z = ca.DM(x0)
    out = []
    for u in plan:
        z = F(z, ca.DM(u))
        out.append([float(v) for v in z.full().ravel()])
    return out


# ------------------------------------------------------------------------------------------
# The NLP (multiple shooting), built once per problem structure
# ------------------------------------------------------------------------------------------


class Problem:
    def __init__(self, pb):
        t0 = time.perf_counter()
        check_problem(pb)
        self.pb = pb
        m = pb["model"]
        n = pb["horizon"]
        n_obs = pb["n_obs"]
        nx, lo, hi = model_info(m)
        self.n, self.nx, self.n_obs = n, nx, n_obs
        self.lo, self.hi = lo, hi
        scale = [0.5 * (hi[0] - lo[0]), 0.5 * (hi[1] - lo[1])]
        center = [0.5 * (hi[0] + lo[0]), 0.5 * (hi[1] + lo[1])]
        self.stage = stage_function(pb)
        euler = euler_function(m, nx, pb["dt"])
        nw = n * (2 + nx)
        w = ca.MX.sym("w", nw)
        # parameters: x0, stage corners (stages 1..N), weights
        npar = nx + n * 8 * n_obs + max(n_obs, 1)
        par = ca.MX.sym("p", npar)
        x0 = par[:nx]
        wts = par[npar - max(n_obs, 1) :]
        rho, rho_road, wu = pb["rho"], pb["rho_road"], pb["input_weight"]
        J = 0
        g = []
        zk = x0
        for k in range(n):
            base = k * (2 + nx)
            uk = w[base : base + 2]
            znext = w[base + 2 : base + 2 + nx]
            g.append(znext - euler(zk, uk))
            oc = par[nx + k * 8 * n_obs : nx + (k + 1) * 8 * n_obs] if n_obs > 0 else ca.MX.zeros(0)
            e, po, pr = self.stage(znext[:3], oc, wts)
            J += e + rho * po + rho_road * pr
            for j in range(2):
                s = (uk[j] - center[j]) / scale[j]
                J += wu * s * s
            zk = znext
        nlp = {"x": w, "p": par, "f": J, "g": ca.vertcat(*g)}
        opts = {
            "ipopt.print_level": 0,
            "ipopt.sb": "yes",
            "print_time": False,
            "ipopt.max_iter": 500,
            "ipopt.tol": 1e-8,
        }
        opts["expand"] = pb.get("expand", False)
        if pb.get("jit", False):
            # compile the NLP's functions (and their derivatives) with the system C compiler
            opts.update({"jit": True, "compiler": "shell", "jit_options": {"flags": ["-O1"], "verbose": False}})
        for k, v in (pb.get("ipopt") or {}).items():
            opts["ipopt." + k] = v
        self.solver = ca.nlpsol("ipopt_mpc", "ipopt", nlp, opts)
        lbw, ubw = [], []
        for k in range(n):
            lbw += lo + [-ca.inf] * nx
            ubw += hi + [ca.inf] * nx
        self.lbw, self.ubw = lbw, ubw
        self.ng = n * nx
        self.build_time = time.perf_counter() - t0
        self.built_reported = False

    def params(self, x0, obstacles, weights):
        n, n_obs = self.n, self.n_obs
        p = list(x0)
        if len(obstacles) != n + 1:
            raise ValueError(f"obstacles: {len(obstacles)} stages, expected N+1 = {n + 1}")
        for k in range(1, n + 1):
            st = obstacles[k]
            if len(st) != n_obs:
                raise ValueError(f"obstacles[{k}]: {len(st)} obstacles, expected {n_obs}")
            for o in st:
                for c in o:
                    p += [c[0], c[1]]
        p += list(weights) if n_obs > 0 else [0.0]
        return p

    def solve(self, x0, obstacles, weights, warm):
        if len(warm) != self.n:
            raise ValueError(f"warm: {len(warm)} inputs, expected N = {self.n}")
        p = self.params(x0, obstacles, weights)
        zs = rollout(self.pb["model"], self.pb["dt"], x0, warm)
        w0 = []
        for k in range(self.n):
            w0 += [min(max(warm[k][j], self.lo[j]), self.hi[j]) for j in range(2)] + zs[k]
        t0 = time.perf_counter()
        sol = self.solver(x0=w0, p=p, lbx=self.lbw, ubx=self.ubw, lbg=0, ubg=0)
        t1 = time.perf_counter()
        st = self.solver.stats()
        wv = sol["x"].full().ravel()
        plan = [[float(wv[k * (2 + self.nx)]), float(wv[k * (2 + self.nx) + 1])] for k in range(self.n)]
        out = {
            "plan": plan,
            "objective": float(sol["f"]),
            "iterations": int(st.get("iter_count", -1)),
            "status": st.get("return_status", "?"),
            "success": bool(st.get("success", False)),
            "solve_time": t1 - t0,
        }
        if not self.built_reported:
            out["build_time"] = self.build_time
            self.built_reported = True
        return out


_cache = {}


def get_problem(pb):
    key = json.dumps({k: v for k, v in pb.items()}, sort_keys=True)
    if key not in _cache:
        _cache[key] = Problem(pb)
    return _cache[key]


def stage_values(pb, poses, obstacles, weights):
    check_problem(pb)
    pb = dict(pb)
    pb["n_obs"] = len(obstacles)
    f = stage_function(pb)
    oc = [c for o in obstacles for corner in o for c in corner]
    out = {"energy": [], "penalty_obs": [], "penalty_road": []}
    for pose in poses:
        e, po, pr = f(pose, oc, list(weights) if weights else [0.0])
        out["energy"].append(float(e))
        out["penalty_obs"].append(float(po))
        out["penalty_road"].append(float(pr))
    return out


def handle(req):
    cmd = req.get("cmd")
    if cmd == "solve":
        prob = get_problem(req["problem"])
        return prob.solve(req["x0"], req["obstacles"], req["weights"], req["warm"])
    if cmd == "stage":
        return stage_values(req["problem"], req["poses"], req["obstacles"], req["weights"])
    if cmd == "ping":
        return {"casadi": ca.__version__}
    raise ValueError(f"cmd = {cmd!r}: expected solve, stage or ping")


def main():
    # the protocol owns the real stdout; anything the C libraries print goes to stderr
    proto = os.fdopen(os.dup(1), "w")
    os.dup2(2, 1)
    sys.stdout = sys.stderr
    for line in sys.stdin:
        line = line.strip()
        if not line:
            continue
        try:
            reply = handle(json.loads(line))
        except Exception as e:  # report to the driver, keep serving
            reply = {"error": f"{type(e).__name__}: {e}"}
        proto.write(json.dumps(reply) + "\n")
        proto.flush()


if __name__ == "__main__":
    main()
