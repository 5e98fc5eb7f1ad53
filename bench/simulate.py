"""Benchmark of railvib.physics: a T2006 passage over a pulse joint (1 mm × 5 mm), 3.5 s
of travel at 30 km/h at the converged step, on one core, as a real-time factor; and the
same equations (same vehicle, track section, contact, defect, moving section) integrated
by scipy.integrate.solve_ivp(method="Radau") with an analytic Jacobian over the first
``--ivp-s`` seconds (default 0.5 s, about a minute; 1.2 s would include the first impact
at 0.98 s and take much longer).

    ./run python bench/simulate.py [--ivp-s 0.5] [--repeat 3]

Prints a few lines of detail and, last, one JSON line:
{"realtime_factor": …, "speedup_vs_solve_ivp": …, "dt_s": …, ...}. ``dt_s`` is the
converged step, used while a wheelset is at the defect; then the kernel steps
``dt_coarse_s`` while the impact response settles and ``dt_rolling_s`` on plain track
(``realtime_factor_fine_step_throughout`` is the run at ``dt_s`` throughout). The
speed-up compares wall time per simulated second: solve_ivp over its span against the
full 3.5 s passage (all six impacts); ``speedup_same_span`` compares both over the
solve_ivp span.
"""
from __future__ import annotations

import os

for _v in ("NUMBA_NUM_THREADS", "OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ[_v] = "1"  # one core

import argparse  # noqa: E402
import json  # noqa: E402
import math  # noqa: E402
import time  # noqa: E402

import numpy as np  # noqa: E402
from scipy.integrate import solve_ivp  # noqa: E402

from railvib.physics import Defect, simulate_passage  # noqa: E402
from railvib.physics import passage  # noqa: E402

SPEED_M_S = 30 / 3.6
DURATION_S = 3.5
DEFECT = Defect("pulse", 1e-3, 5e-3)


def kernel_run(repeat: int):
    simulate_passage("t2006", "ballasted", DEFECT, SPEED_M_S, duration_s=0.05)  # JIT compile / load cache
    best, res = math.inf, None
    for _ in range(repeat):
        t0 = time.perf_counter()
        res = simulate_passage("t2006", "ballasted", DEFECT, SPEED_M_S, duration_s=DURATION_S)
        best = min(best, time.perf_counter() - t0)
    return best, res


class IvpModel:
    """The kernel's equations as a first-order ODE y = [u, v, q, p] (track and vehicle
    displacements and velocities), contact forces from the same Hertz law with the same
    local rail flexibility, the same defect table; the track section shifts by one bay at
    the same positions (the integration restarts there with the shifted state)."""

    def __init__(self, s):
        self.s = s
        tm, vm = s.tm, s.vm
        self.nt, self.nv = tm.n_dof, vm.M.shape[0]
        self.Minv_t = np.linalg.inv(tm.M.toarray())
        self.K_t, self.C_t = tm.K.toarray(), tm.C.toarray()
        self.Minv_v = np.linalg.inv(vm.M)
        self.nw = len(s.F0)
        self.E = np.zeros((self.nv, self.nw))
        self.E[vm.contact_dof, np.arange(self.nw)] = 1.0
        x0, dx, val = s.def_tab
        self.def_x = x0 + dx * np.arange(len(val))
        self.def_v = val
        self.x0w = s.window_x0
        self.A_t = np.block([[np.zeros((self.nt, self.nt)), np.eye(self.nt)],
                             [-self.Minv_t @ self.K_t, -self.Minv_t @ self.C_t]])
        self.A_v = np.block([[np.zeros((self.nv, self.nv)), np.eye(self.nv)],
                             [-self.Minv_v @ vm.K, -self.Minv_v @ vm.C]])
        self.n_calls = 0

    def geometry(self, t):
        s = self.s
        xa = s.x0 + s.speed * t
        rows, flex = np.zeros((self.nw, self.nt)), np.zeros(self.nw)
        for j, x in enumerate(xa - self.x0w):
            dofs, N, fl = s.tm.shape_vector(x)
            rows[j, dofs] = N
            flex[j] = fl
        r = np.interp(xa, self.def_x, self.def_v, left=0.0, right=s.defect.final_height_m)
        return rows, flex, r

    def contact(self, t, u, q):
        rows, flex, r = self.geometry(t)
        a = q[self.s.vm.contact_dof] - rows @ u + r  # free compression
        kh = self.s.k_h
        F = np.zeros(self.nw)
        on = a > 0
        d = np.where(on, a, 0.0)
        for _ in range(60):  # F = K_H d^1.5 with d = a − flex F (vectorised Newton)
            g = d - a + flex * kh * d**1.5
            dn = np.where(on, np.clip(d - g / (1 + 1.5 * flex * kh * np.sqrt(d)), 0.0, a), 0.0)
            if np.all(np.abs(dn - d) <= 1e-16 + 1e-13 * d):
                d = dn
                break
            d = dn
        F = kh * d**1.5
        klin = np.where(on, 1.5 * kh * np.sqrt(d), 0.0)
        return F, rows, klin / (1 + flex * klin)

    def rhs(self, t, y):
        self.n_calls += 1
        nt, nv = self.nt, self.nv
        u, v, q, p = y[:nt], y[nt:2 * nt], y[2 * nt:2 * nt + nv], y[2 * nt + nv:]
        F, rows, _ = self.contact(t, u, q)
        dv = self.Minv_t @ (rows.T @ F - self.C_t @ v - self.K_t @ u)
        dp = self.Minv_v @ (self.s.vm.gravity_n - self.E @ F - self.s.vm.C @ p - self.s.vm.K @ q)
        return np.concatenate([v, dv, p, dp])

    def jac(self, t, y):
        nt, nv = self.nt, self.nv
        u, q = y[:nt], y[2 * nt:2 * nt + nv]
        _, rows, kk = self.contact(t, u, q)
        J = np.zeros((2 * (nt + nv),) * 2)
        J[:2 * nt, :2 * nt] = self.A_t
        J[2 * nt:, 2 * nt:] = self.A_v
        Nk = rows.T * kk  # dF/dq_cd = kk, dF/du = −kk N
        J[nt:2 * nt, :nt] -= self.Minv_t @ (Nk @ rows)
        J[nt:2 * nt, 2 * nt:2 * nt + nv] += self.Minv_t @ (Nk @ self.E.T)
        J[2 * nt + nv:, :nt] += self.Minv_v @ (self.E * kk) @ rows
        J[2 * nt + nv:, 2 * nt:2 * nt + nv] -= self.Minv_v @ (self.E * kk) @ self.E.T
        return J


def ivp_run(t_end: float, rtol: float):
    s = passage.prepare("t2006", "ballasted", DEFECT, SPEED_M_S, duration_s=DURATION_S)
    m = IvpModel(s)
    nt, nv = m.nt, m.nv
    y = np.concatenate([s.u0, np.zeros(nt), s.q0, np.zeros(nv)])
    atol = np.concatenate([np.full(nt, 1e-10), np.full(nt, 1e-7), np.full(nv, 1e-10), np.full(nv, 1e-7)])
    ts, Fs = [], []
    t = 0.0
    dpb = s.tm.dofs_per_bay
    t0 = time.perf_counter()
    while t < t_end - 1e-12:
        t_shift = (m.x0w + s.shift_front_m - s.x0[0]) / s.speed  # leading wheel reaches the shift point
        t1 = min(t_end, t_shift) if t_shift > t else t_end
        grid = 1e-4 * np.arange(math.ceil(t / 1e-4 - 1e-9), math.floor(t1 / 1e-4 + 1e-9) + 1)
        grid = np.append(grid[(grid >= t) & (grid < t1)], t1)  # a 0.1 ms output grid, and the segment end
        sol = solve_ivp(m.rhs, (t, t1), y, method="Radau", jac=m.jac, rtol=rtol, atol=atol, t_eval=grid)
        if not sol.success:
            raise RuntimeError(sol.message)
        for tk, yk in zip(sol.t[:-1], sol.y.T[:-1]):
            ts.append(tk)
            Fs.append(m.contact(tk, yk[:nt], yk[2 * nt:2 * nt + nv])[0])
        y = sol.y[:, -1].copy()
        t = t1
        if t < t_end and abs(t - t_shift) < 1e-12:  # move the track section by one bay
            for part in (slice(0, nt), slice(nt, 2 * nt)):
                z = y[part].copy()
                z[:-dpb] = z[dpb:]
                z[-dpb:] = 0.0
                y[part] = z
            m.x0w += s.trk.sleeper_spacing_m
    return time.perf_counter() - t0, np.array(ts), np.array(Fs).T, m.n_calls


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--ivp-s", type=float, default=0.5, help="span integrated by solve_ivp [s] (>= 0.5)")
    ap.add_argument("--rtol", type=float, default=1e-6, help="solve_ivp relative tolerance")
    ap.add_argument("--repeat", type=int, default=3, help="kernel repetitions (best time)")
    args = ap.parse_args()
    t_kernel, res = kernel_run(args.repeat)
    rtf = DURATION_S / t_kernel
    sub, rate = passage.step_schedule(passage.prepare("t2006", "ballasted", DEFECT, SPEED_M_S, duration_s=DURATION_S))
    counts = [int((rate == r).sum()) for r in range(3)]
    print(f"kernel: {DURATION_S} s of travel in {t_kernel:.3f} s (best of {args.repeat}), real-time factor {rtf:.1f}; "
          f"{len(sub)} steps: {counts[0]} of {res.dt_s:g} s at the defect, {counts[1]} of {res.dt_coarse_s:g} s "
          f"while the impact response settles, {counts[2]} of {res.dt_rolling_s:g} s rolling on plain track; "
          f"peaks {np.round(res.peak_force_n / 1e3, 1).tolist()} kN")
    # the kernel over the solve_ivp span alone
    t_span = max(args.ivp_s, 0.5)
    tk = time.perf_counter()
    simulate_passage("t2006", "ballasted", DEFECT, SPEED_M_S, duration_s=t_span)
    short_t = time.perf_counter() - tk
    tu = time.perf_counter()
    uniform = simulate_passage("t2006", "ballasted", DEFECT, SPEED_M_S, duration_s=DURATION_S, coarse_factor=1)
    t_uniform = time.perf_counter() - tu
    print(f"kernel with the fine step throughout: {t_uniform:.3f} s, real-time factor {DURATION_S / t_uniform:.1f}; "
          f"max |ΔF| against the default two-step run "
          f"{np.abs(uniform.force_n - res.force_n).max() / 1e3:.2f} kN "
          f"(peaks {np.abs(uniform.peak_force_n - res.peak_force_n).max():.0f} N apart)")
    t_ivp, t_i, F_i, n_calls = ivp_run(t_span, args.rtol)
    k = np.searchsorted(res.time_s, t_i - 1e-9)
    diff = np.abs(F_i - res.force_n[:, k]).max()
    peak_ivp = F_i[0].max()
    print(f"solve_ivp Radau (rtol {args.rtol:g}, analytic Jacobian): {t_span} s in {t_ivp:.2f} s, {n_calls} rhs calls; "
          f"kernel on the same span {short_t:.3f} s; max |ΔF| {diff / 1e3:.2f} kN on the 0.1 ms grid; "
          f"peak of ws1 {peak_ivp / 1e3:.1f} kN (kernel {res.force_n[0, res.time_s <= t_span].max() / 1e3:.1f} kN "
          f"on the same grid: {res.force_n[0, k].max() / 1e3:.1f} kN)")
    speedup = (t_ivp / t_span) / (t_kernel / DURATION_S)
    print(json.dumps({"realtime_factor": round(rtf, 2), "speedup_vs_solve_ivp": round(speedup, 1), "dt_s": res.dt_s,
                      "dt_coarse_s": res.dt_coarse_s, "dt_rolling_s": res.dt_rolling_s,
                      "steps": {"fine": counts[0], "coarse": counts[1], "rolling": counts[2]},
                      "kernel_s": round(t_kernel, 4),
                      "solve_ivp_s": round(t_ivp, 3), "solve_ivp_span_s": t_span,
                      "speedup_same_span": round(t_ivp / short_t, 1),
                      "realtime_factor_fine_step_throughout": round(DURATION_S / t_uniform, 2),
                      "max_force_difference_kn": round(diff / 1e3, 3)}))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
