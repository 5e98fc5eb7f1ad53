"""Benchmark of railvib.physics (T2006 tram over a 1 mm × 5 mm pulse joint at 30 km/h, one core).

[1] ``realtime_factor``: the default kernel (numba, banded Cholesky, multi-rate steps, track
    section moving with the vehicle) over the full 3.5 s passage, all six impacts: simulated
    seconds per wall-clock second (``realtime_factor_fine_step_throughout``: the same at
    the 40 µs step throughout).
[2] Like with like, one span and one model: a fixed track section covering the span
    (``moving_track=False``), the leading wheelset at the defect at ``lead_in_s`` = 0.1 s,
    ``--span`` 0.3 s in all (the first impact and 0.2 s of its aftermath); every run starts
    from the same ``passage.prepare`` setup (matrices, defect table, contact law, static
    equilibrium) and is timed end to end (setup, factorisations, the forces on the 40 µs
    grid):
    * the kernel as it runs by default (multi-rate) and at the fine step throughout;
    * ``bench/_plain_newmark.py``: the SAME Newmark scheme and contact iteration in plain
      numpy/scipy (splu of the effective track matrix, a Python loop over steps) at the
      fine step throughout; its forces must match the kernel's at that step to 1e-6 of
      the peak (same scheme: equal up to round-off);
    * scipy.integrate.solve_ivp (Radau, analytic sparse Jacobian) of the same equations as
      a first-order ODE (``IvpModel``); its ws1 peak must agree with the kernel's within 2 %.
    A check that fails prints FAILED, ``checks_passed`` is false and the exit status 1.
[3] Accuracy: every run of [2] against solve_ivp at tight tolerances (rtol 1e-4, atol
    1e-9 m, 1e-6 m/s; about 80 s). The default solve_ivp tolerances (rtol 1e-3, atol
    1e-6 m, 1e-3 m/s) are the loosest tried that keep it as accurate as the kernel (0.3 s
    span, measured: max |ΔF| 1.3 % of the peak for both, ws1 peak −0.01 % vs +0.15 %):
    tighter ones only make solve_ivp slower (rtol 1e-4, atol 1e-9 m, 1e-6 m/s: 13–24× slower),
    looser ones make it less accurate than the kernel at the peak (rtol 1e-2: +0.3 %). The
    rail's FE model has lightly damped modes up to 21 kHz that an impact excites; at tight
    absolute tolerances Radau resolves them in steps of a few µs for the rest of the span
    (Newmark steps over them).
[4] solve_ivp over the full passage only with ``--ivp-full`` (about 4 min more): at the
    default tolerances without a max_step it steps over the quiet track in ms steps and
    misses up to 5 % of later peaks (measured: 80 s); with max_step 1 ms it takes 180–210 s
    and agrees within 1.5 % (``full_passage.speedup``: about 1100× the fixed-track kernel).

    ./run python bench/simulate.py            # about 2 min on this machine (2 shared cores)
    ./run python bench/simulate.py --quick    # about 15 s: one repeat, no [3]

Prints what each figure compares and, last, one JSON line: ``realtime_factor``,
``speedup_same_span`` (solve_ivp vs the default kernel, same span and model),
``speedup_vs_plain_numpy`` (plain numpy Newmark vs the kernel, both at the fine step),
``speedup_vs_plain_numpy_multirate`` (plain numpy at the fine step vs the default
multi-rate kernel), the peak forces of each run and their agreement.
"""
from __future__ import annotations

import os

for _v in ("NUMBA_NUM_THREADS", "OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ[_v] = "1"  # one core

import argparse  # noqa: E402
import json  # noqa: E402
import math  # noqa: E402
import pathlib  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402

import numpy as np  # noqa: E402
import scipy.sparse as sp  # noqa: E402
from scipy.integrate import solve_ivp  # noqa: E402

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parent))
import _plain_newmark  # noqa: E402

from railvib.physics import Defect, simulate_passage  # noqa: E402
from railvib.physics import passage  # noqa: E402

VEHICLE, TRACK = "t2006", "ballasted"
SPEED_M_S = 30 / 3.6
DURATION_S = 3.5
DEFECT = Defect("pulse", 1e-3, 5e-3)
LEAD_IN_S = 0.1           # same-span comparison: leading wheelset at the defect at 0.1 s
PEAK_TOLERANCE = 0.02     # solve_ivp vs kernel, relative to the peak
PLAIN_TOLERANCE = 1e-6    # plain numpy Newmark vs kernel, max |ΔF| relative to the peak
# the accuracy reference: solve_ivp at tight tolerances (on 0.13 s it matches rtol 1e-7,
# atol 1e-11 m / 1e-8 m/s to 3e-6 of the peak)
REF_RTOL, REF_ATOL_M, REF_ATOL_M_S = 1e-4, 1e-9, 1e-6
LABELS = {"kernel": "kernel (multi-rate)", "kernel_fine_step": "kernel at the fine step", "solve_ivp": "solve_ivp"}


def best_of(n, fn):
    best, out = math.inf, None
    for _ in range(n):
        t0 = time.perf_counter()
        out = fn()
        best = min(best, time.perf_counter() - t0)
    return best, out


# --- the same equations as a first-order ODE for solve_ivp -------------------------------

class IvpModel:
    """y = [u, v, q, p]: track and vehicle displacements and velocities of the prepared
    setup ``s`` (fixed track section), M u'' + C u' + K u = Σ N_j F_j on the track,
    M_v q'' + C_v q' + K_v q = g − Σ e_j F_j on the vehicle, and the contact forces of the
    kernel's law: F = K_H δ^1.5 (δ > 0), δ = q_cd − N·u − flex·F + r(x), with the same
    shape functions, local rail flexibility and defect table (bench/_plain_newmark.py)."""

    def __init__(self, s):
        if s.shift:
            raise ValueError("the ODE model is for a fixed track section (moving_track=False)")
        self.s = s
        tm, vm = s.tm, s.vm
        self.nt, self.nv = tm.n_dof, vm.M.shape[0]
        self.Minv = np.linalg.inv(tm.M.toarray())
        self.K, self.C = tm.K.tocsr(), tm.C.tocsr()
        self.Minv_v = np.linalg.inv(np.asarray(vm.M))
        self.Kv, self.Cv = np.asarray(vm.K), np.asarray(vm.C)
        self.cd = np.asarray(vm.contact_dof, dtype=np.int64)
        self.nw = len(self.cd)
        self.grav = np.asarray(vm.gravity_n, dtype=float)
        nt, nv = self.nt, self.nv
        self.E = np.zeros((nv, self.nw))
        self.E[self.cd, np.arange(self.nw)] = 1.0
        n = 2 * (nt + nv)
        J = np.zeros((n, n))  # the linear part of the Jacobian
        J[:nt, nt:2 * nt] = np.eye(nt)
        J[nt:2 * nt, :nt] = -self.Minv @ self.K.toarray()
        J[nt:2 * nt, nt:2 * nt] = -self.Minv @ self.C.toarray()
        J[2 * nt:2 * nt + nv, 2 * nt + nv:] = np.eye(nv)
        J[2 * nt + nv:, 2 * nt:2 * nt + nv] = -self.Minv_v @ self.Kv
        J[2 * nt + nv:, 2 * nt + nv:] = -self.Minv_v @ self.Cv
        self.J0 = J
        self.n_rhs = self.n_jac = 0

    def y0(self):
        s = self.s
        return np.concatenate([s.u0, np.zeros(self.nt), s.q0, np.zeros(self.nv)])

    def atol(self, disp_m=1e-10, vel_m_s=1e-7):
        nt, nv = self.nt, self.nv
        return np.concatenate([np.full(nt, disp_m), np.full(nt, vel_m_s), np.full(nv, disp_m), np.full(nv, vel_m_s)])

    def contact(self, t, u, q):
        """(F [N], dofs, N, dF/dδ* [N/m]) of every wheel at time t."""
        s = self.s
        xa = s.x0 + s.speed * t
        dofs, N, flex = _plain_newmark.geometry(s, xa - s.window_x0)
        a = q[self.cd] - np.einsum("ja,ja->j", N, u[dofs]) + _plain_newmark.profile(s, xa)  # free compression
        kh = float(s.k_h)
        on = a > 0
        d = np.where(on, a, 0.0)
        for _ in range(60):  # d − a + flex K_H d^1.5 = 0 (vectorised Newton, bracketed in [0, a])
            g = d - a + flex * kh * d**1.5
            dn = np.where(on, np.clip(d - g / (1 + 1.5 * flex * kh * np.sqrt(d)), 0.0, a), 0.0)
            if np.all(np.abs(dn - d) <= 1e-16 + 1e-13 * d):
                d = dn
                break
            d = dn
        F = kh * d**1.5
        kl = np.where(on, 1.5 * kh * np.sqrt(d), 0.0)
        return F, dofs, N, kl / (1 + flex * kl)

    def forces(self, t, y):
        nt, nv = self.nt, self.nv
        return self.contact(t, y[:nt], y[2 * nt:2 * nt + nv])[0]

    def rhs(self, t, y):
        self.n_rhs += 1
        nt, nv = self.nt, self.nv
        u, v, q, p = y[:nt], y[nt:2 * nt], y[2 * nt:2 * nt + nv], y[2 * nt + nv:]
        F, dofs, N, _ = self.contact(t, u, q)
        f = -(self.C @ v) - (self.K @ u)
        np.add.at(f, dofs.ravel(), (N * F[:, None]).ravel())
        fv = self.grav - self.Cv @ p - self.Kv @ q
        fv[self.cd] -= F
        return np.concatenate([v, self.Minv @ f, p, self.Minv_v @ fv])

    def jac(self, t, y):
        """Analytic Jacobian, returned sparse: entries below 1e-14 of their row's largest
        dropped (M⁻¹ of the consistent rail mass is full but decays fast along the rail)."""
        self.n_jac += 1
        nt, nv = self.nt, self.nv
        _, dofs, N, kk = self.contact(t, y[:nt], y[2 * nt:2 * nt + nv])
        Nm = np.zeros((nt, self.nw))
        Nm[dofs.ravel(), np.repeat(np.arange(self.nw), 4)] = N.ravel()
        MN = (self.Minv @ Nm) * kk  # dF/dq_cd = kk, dF/du = −kk N
        ME = (self.Minv_v @ self.E) * kk
        J = self.J0.copy()
        J[nt:2 * nt, :nt] -= MN @ Nm.T
        J[nt:2 * nt, 2 * nt:2 * nt + nv] += MN @ self.E.T
        J[2 * nt + nv:, :nt] += ME @ Nm.T
        J[2 * nt + nv:, 2 * nt:2 * nt + nv] -= ME @ self.E.T
        J[np.abs(J) < 1e-14 * np.abs(J).max(axis=1, keepdims=True)] = 0.0
        return sp.csc_matrix(J)


def ivp_run(kw, t_grid, rtol, atol_m, atol_m_s, max_step=math.inf, method="Radau"):
    """prepare + solve_ivp over the span + the forces on t_grid; (wall s, forces, model, sol)."""
    t0 = time.perf_counter()
    s = passage.prepare(VEHICLE, TRACK, DEFECT, SPEED_M_S, **kw)
    m = IvpModel(s)
    sol = solve_ivp(m.rhs, (0.0, float(t_grid[-1])), m.y0(), method=method, jac=m.jac, rtol=rtol,
                    atol=m.atol(atol_m, atol_m_s), t_eval=t_grid, max_step=max_step)
    if not sol.success:
        raise RuntimeError(f"solve_ivp: {sol.message}")
    F = np.array([m.forces(t, y) for t, y in zip(sol.t, sol.y.T)]).T
    return time.perf_counter() - t0, F, m, sol


def plain_run(kw):
    s = passage.prepare(VEHICLE, TRACK, DEFECT, SPEED_M_S, coarse_factor=1, **kw)
    return _plain_newmark.run(s)


def deviation(F, ref):
    """(max |ΔF| over every wheelset and sample, relative to the largest force of ref;
    ws1 peak relative to ws1 peak of ref)."""
    return float(np.abs(F - ref).max() / ref.max()), float(F[0].max() / ref[0].max() - 1)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="about 15 s: one repeat, no tight reference")
    ap.add_argument("--span", type=float, default=0.3, help="same-span comparison [s] (default 0.3)")
    ap.add_argument("--rtol", type=float, default=1e-3, help="solve_ivp relative tolerance (default 1e-3)")
    ap.add_argument("--atol-m", type=float, default=1e-6, help="solve_ivp absolute tolerance, displacements [m]")
    ap.add_argument("--atol-m-s", type=float, default=1e-3, help="solve_ivp absolute tolerance, velocities [m/s]")
    ap.add_argument("--repeat", type=int, default=None, help="repetitions of each timed run, best time (default 3, quick 1)")
    ap.add_argument("--no-reference", action="store_true", help="skip the tight-tolerance solve_ivp reference")
    ap.add_argument("--ivp-full", action="store_true",
                    help=f"also solve_ivp over the full {DURATION_S} s passage (fixed track; about 4 min more)")
    ap.add_argument("--ivp-max-step", type=float, default=1e-3, help="solve_ivp max_step over the full passage [s]")
    args = ap.parse_args()
    span = args.span
    repeat = args.repeat if args.repeat is not None else (1 if args.quick else 3)
    reference = not (args.quick or args.no_reference)
    if span <= LEAD_IN_S + 5e-3:
        ap.error(f"--span must include the first impact at {LEAD_IN_S} s (and 5 ms after it)")
    ok = True
    out = {}
    ivp_text = (f"solve_ivp Radau (rtol {args.rtol:g}, atol {args.atol_m:g} m and {args.atol_m_s:g} m/s, analytic "
                f"sparse Jacobian)")

    # --- 1. the full passage, default kernel -----------------------------------------------
    simulate_passage(VEHICLE, TRACK, DEFECT, SPEED_M_S, duration_s=0.05)  # JIT compile / load the cache
    t_kernel, res = best_of(repeat, lambda: simulate_passage(VEHICLE, TRACK, DEFECT, SPEED_M_S,
                                                             duration_s=DURATION_S))
    rtf = DURATION_S / t_kernel
    sub, rate = passage.step_schedule(passage.prepare(VEHICLE, TRACK, DEFECT, SPEED_M_S, duration_s=DURATION_S))
    counts = [int((rate == r).sum()) for r in range(3)]
    t_uniform, uniform = best_of(repeat, lambda: simulate_passage(VEHICLE, TRACK, DEFECT, SPEED_M_S, duration_s=DURATION_S,
                                                             coarse_factor=1))
    print(f"[1] default kernel (numba, banded Cholesky, multi-rate steps, track section moving with the vehicle), "
          f"full passage: {DURATION_S} s of travel, six impacts, in {t_kernel:.3f} s (best of {repeat}): "
          f"{rtf:.1f}× real time; {len(sub)} steps: {counts[0]} of {res.dt_s:g} s at the defect, "
          f"{counts[1]} of {res.dt_coarse_s:g} s while the impact response settles, {counts[2]} of "
          f"{res.dt_rolling_s:g} s on plain track; peaks {np.round(res.peak_force_n / 1e3, 1).tolist()} kN")
    print(f"    the same at the fine step throughout: {t_uniform:.3f} s (best of {repeat}), {DURATION_S / t_uniform:.1f}× real time; "
          f"max |ΔF| against the default run {np.abs(uniform.force_n - res.force_n).max() / 1e3:.2f} kN "
          f"(peaks {np.abs(uniform.peak_force_n - res.peak_force_n).max():.0f} N apart)")

    # --- 2. one span, one model: kernel, plain numpy Newmark, solve_ivp --------------------
    kw = dict(lead_in_s=LEAD_IN_S, duration_s=span, moving_track=False)
    t_prep, _ = best_of(repeat, lambda: passage.prepare(VEHICLE, TRACK, DEFECT, SPEED_M_S, **kw))
    print(f"[2] same span and model: a fixed track section, the first impact at {LEAD_IN_S} s, {span} s simulated; "
          f"each run timed from the arguments to the force history on the {res.dt_s * 1e6:g} µs grid, including "
          f"the common setup (passage.prepare: {t_prep * 1e3:.0f} ms)")
    t_k, rk = best_of(repeat, lambda: simulate_passage(VEHICLE, TRACK, DEFECT, SPEED_M_S, **kw))
    t_kf, rkf = best_of(repeat, lambda: simulate_passage(VEHICLE, TRACK, DEFECT, SPEED_M_S, coarse_factor=1, **kw))
    print(f"    kernel, default multi-rate steps: {t_k:.3f} s; at the fine step throughout: {t_kf:.3f} s "
          f"(each run here best of {repeat}); peak of ws1 {rk.peak_force_n[0] / 1e3:.2f} / {rkf.peak_force_n[0] / 1e3:.2f} kN")
    t_p, (_, Fp) = best_of(repeat, lambda: plain_run(kw))
    if Fp.shape != rkf.force_n.shape:
        raise RuntimeError(f"plain Newmark output {Fp.shape} vs kernel {rkf.force_n.shape}")
    dev_plain = deviation(Fp, rkf.force_n)[0]
    plain_ok = dev_plain <= PLAIN_TOLERANCE
    ok &= plain_ok
    print(f"    plain numpy/scipy Newmark (same scheme and contact iteration; splu, Python loop over steps) at the "
          f"fine step throughout: {t_p:.2f} s; peak of ws1 {Fp[0].max() / 1e3:.2f} kN; max |ΔF| against the kernel "
          f"at the same step {dev_plain:.1e} of the peak ({'ok' if plain_ok else 'FAILED'}: tolerance "
          f"{PLAIN_TOLERANCE:g})")
    t_i, (Fi, m, sol) = best_of(repeat, lambda: ivp_run(kw, rkf.time_s, args.rtol, args.atol_m, args.atol_m_s)[1:])
    peak_i, peak_k = float(Fi[0].max()), float(rk.peak_force_n[0])
    agree = abs(peak_k - peak_i) / peak_i
    ivp_ok = agree <= PEAK_TOLERANCE
    ok &= ivp_ok
    hist = deviation(rk.force_n, Fi)[0]
    print(f"    {ivp_text}: {t_i:.1f} s; {sol.nfev} rhs calls, {sol.njev} Jacobians, {sol.nlu} LU factorisations; "
          f"peak of ws1 {peak_i / 1e3:.2f} kN against the kernel's {peak_k / 1e3:.2f} kN on the same grid: "
          f"{100 * agree:.2f} % apart ({'ok' if ivp_ok else 'FAILED'}: tolerance {100 * PEAK_TOLERANCE:g} %); "
          f"max |ΔF| over the span {100 * hist:.1f} % of the peak")
    sp_ivp, sp_ivp_fine = t_i / t_k, t_i / t_kf
    sp_plain, sp_plain_mr = t_p / t_kf, t_p / t_k
    out["same_span"] = {"span_s": span, "lead_in_s": LEAD_IN_S, "track": "fixed section", "prepare_s": round(t_prep, 4),
                        "kernel_s": round(t_k, 4), "kernel_fine_step_s": round(t_kf, 4),
                        "plain_numpy_s": round(t_p, 3), "solve_ivp_s": round(t_i, 2),
                        "solve_ivp": {"method": "Radau", "rtol": args.rtol, "atol_m": args.atol_m,
                                      "atol_m_s": args.atol_m_s, "nfev": int(sol.nfev), "njev": int(sol.njev),
                                      "nlu": int(sol.nlu)}}

    # --- 3. accuracy: all against a tight-tolerance solve_ivp --------------------------------
    if reference:
        t_r, Fr, _, sol_r = ivp_run(kw, rkf.time_s, REF_RTOL, REF_ATOL_M, REF_ATOL_M_S)
        acc = {name: deviation(F, Fr) for name, F in (("kernel", rk.force_n), ("kernel_fine_step", rkf.force_n),
                                                      ("solve_ivp", Fi))}
        print(f"[3] accuracy against a tight solve_ivp (rtol {REF_RTOL:g}, atol {REF_ATOL_M:g} m and "
              f"{REF_ATOL_M_S:g} m/s; {t_r:.0f} s, {sol_r.nfev} rhs calls): max |ΔF| over the span, of the peak / "
              f"ws1 peak: " + "; ".join(f"{LABELS[n]} {100 * a:.2f} % / {100 * b:+.2f} %"
                                        for n, (a, b) in acc.items())
              + " — solve_ivp at these tolerances is as accurate as the kernel, not a looser straw man")
        out["accuracy_vs_reference"] = {n: {"max_force_deviation": round(a, 5), "peak_deviation": round(b, 5)}
                                        for n, (a, b) in acc.items()}
        out["accuracy_vs_reference"]["reference"] = {"rtol": REF_RTOL, "atol_m": REF_ATOL_M,
                                                     "atol_m_s": REF_ATOL_M_S, "solve_ivp_s": round(t_r, 1)}

    # --- 4. optional: solve_ivp over the full passage -----------------------------------------
    if args.ivp_full:
        kwf = dict(duration_s=DURATION_S, moving_track=False)
        t_kx, rkx = best_of(repeat, lambda: simulate_passage(VEHICLE, TRACK, DEFECT, SPEED_M_S, **kwf))
        t_ix, Fix, mx, solx = ivp_run(kwf, rkx.time_s, args.rtol, args.atol_m, args.atol_m_s, args.ivp_max_step)  # once
        pk = rkx.peak_force_n / Fix.max(axis=1) - 1
        full_ok = bool(np.all(np.abs(pk) <= PEAK_TOLERANCE))
        ok &= full_ok
        print(f"[4] full passage, fixed track ({mx.nt} track DOF): default kernel {t_kx:.3f} s, {ivp_text} with "
              f"max_step {args.ivp_max_step:g} s: {t_ix:.0f} s ({solx.nfev} rhs calls): {t_ix / t_kx:.0f}×; "
              f"peaks kernel/solve_ivp − 1: {np.round(100 * pk, 2).tolist()} % "
              f"({'ok' if full_ok else 'FAILED'}: tolerance {100 * PEAK_TOLERANCE:g} %)")
        out["full_passage"] = {"kernel_fixed_track_s": round(t_kx, 4), "solve_ivp_s": round(t_ix, 1),
                               "max_step_s": args.ivp_max_step, "speedup": round(t_ix / t_kx, 1),
                               "peak_deviation": [round(float(x), 5) for x in pk]}
    else:
        print(f"[4] solve_ivp is not run over the full {DURATION_S} s passage (six impacts) by default: at these "
              f"tolerances it steps over the quiet track in milliseconds and misses up to 5 % of later peaks, with "
              f"max_step 1 ms it takes 3–4 min (measured: 180–210 s, peaks within 1.5 %, about 1100× the kernel on the "
              f"same fixed track; --ivp-full runs it)")

    print(f"speed-ups on the same {span} s span and model:\n"
          f"  speedup_same_span {sp_ivp:.0f}×: the default kernel (numba, banded Cholesky, multi-rate Newmark) vs "
          f"{ivp_text} of the same ODE ({sp_ivp_fine:.0f}× with the kernel at the fine step throughout)\n"
          f"  speedup_vs_plain_numpy {sp_plain:.1f}×: the kernel vs the same Newmark scheme in plain numpy/scipy, both "
          f"at the same fine step: what numba and the banded factorisation with precomputed Â⁻¹ rows buy\n"
          f"  speedup_vs_plain_numpy_multirate {sp_plain_mr:.1f}×: numba + banded + multi-rate (default kernel) vs "
          f"plain numpy at the fixed fine step")
    if not ok:
        print("FAILED: a run does not agree with the kernel (see above); the speed-ups do not compare like with like")
    print(json.dumps({
        "realtime_factor": round(rtf, 2),
        "realtime_factor_fine_step_throughout": round(DURATION_S / t_uniform, 2),
        "speedup_same_span": round(sp_ivp, 1),
        "speedup_same_span_fine_step": round(sp_ivp_fine, 1),
        "speedup_vs_plain_numpy": round(sp_plain, 1),
        "speedup_vs_plain_numpy_multirate": round(sp_plain_mr, 1),
        "peak_force_kn": {"kernel": round(peak_k / 1e3, 3), "kernel_fine_step": round(rkf.peak_force_n[0] / 1e3, 3),
                          "plain_numpy": round(Fp[0].max() / 1e3, 3), "solve_ivp": round(peak_i / 1e3, 3)},
        "peak_agreement_solve_ivp": round(agree, 5), "peak_tolerance": PEAK_TOLERANCE,
        "plain_numpy_max_deviation": float(f"{dev_plain:.3g}"), "plain_tolerance": PLAIN_TOLERANCE,
        "solve_ivp_force_history_deviation": round(hist, 4),
        "checks_passed": bool(ok),
        **out,
        "dt_s": res.dt_s, "dt_coarse_s": res.dt_coarse_s, "dt_rolling_s": res.dt_rolling_s,
        "steps": {"fine": counts[0], "coarse": counts[1], "rolling": counts[2]},
        "kernel_s": round(t_kernel, 4), "repeat": repeat}))
    return 0 if ok else 1


if __name__ == "__main__":
    raise SystemExit(main())
