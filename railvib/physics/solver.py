"""Implicit time integration of the coupled vehicle / track / contact system.

Scheme: Newmark average acceleration (β = 1/4, γ = 1/2; unconditionally stable, no
numerical damping), written in its equivalent trapezoidal form. With s = u_{n+1} + u_n,

    Â s = f_n + f_{n+1} + (4/Δt) M (2/Δt u_n + v_n) + (4/Δt) C u_n,
    Â = K + (2/Δt) C + (4/Δt²) M,   u_{n+1} = s − u_n,   v_{n+1} = (2/Δt)(u_{n+1} − u_n) − v_n,

for the track (banded Â, Cholesky-factorised once) and for the vehicle (small, Â⁻¹ dense).
The track and vehicle are linear; only the contact forces F_j are not. Per step the
contact forces enter through the exact step flexibilities H_jk = N_jᵀ Â_t⁻¹ N_k +
e_jᵀ Â_v⁻¹ e_k (plus the local rail flexibility), and the n_w non-linear equations

    δ_j = δ*_j − Σ_k H_jk F_k,   F_j = K_H max(δ_j, 0)^{3/2}

are solved by a safeguarded Newton iteration per wheel inside Gauss–Seidel sweeps over the
wheels (H is diagonally dominant: the wheels are metres apart). A step that does not
converge is reported with its time and wheel. Â_t⁻¹ is kept dense: its rows give the
track's response to the contact forces (a row decays within a few metres at the fine step,
so only the part above 1e-18 of its peak is added; at the coarse step a second band solve
is cheaper).

Several step sizes, each with its own factorisation: the fine (converged) step while a
wheel is at the defect and shortly after, multiples of it elsewhere (passage.step_schedule);
the state carries over unchanged, as the scheme is one-step.

The track section moves with the vehicle: when the leading wheel has advanced one sleeper
bay, the state is shifted by one bay (the rear bay leaves, a bay at rest enters at the
front). The track is periodic, so this is exact as long as the section ends are at rest,
which the margins beyond the outer wheels ensure (tested against a fixed long track).

The "wheels" above are contacts: one per wheelset for the half vehicle on one rail, two
(left, right) for the whole vehicle on the two-rail track, whose symmetric and
antisymmetric parts are two uncoupled blocks of the track matrix (track.build_two_rails):
each contact loads both blocks, with the weights (1, ±1).
"""
from __future__ import annotations

import numpy as np
from numba import njit


class ConvergenceError(RuntimeError):
    """The contact iteration of one time step did not converge."""


def band_factor_rows(ab_lower: np.ndarray):
    """Cholesky factor of a symmetric positive definite band matrix given in LAPACK lower
    storage ab[i - j, j] = A[i, j] (half-bandwidth up to HB_MAX), rearranged for the kernel's
    solves: (Lrow, Lcol, inv_diag), each row divided by its diagonal entry,
    Lrow[i, k] = L[i, i - k] / L[i, i], Lcol[i, k] = L[i + k, i] / L[i, i] for k = 1..HB_MAX
    (zero outside the matrix and beyond the band), inv_diag[i] = 1 / L[i, i]."""
    import scipy.linalg
    c = scipy.linalg.cholesky_banded(ab_lower, lower=True)  # c[i - j, j] = L[i, j]
    hb1, n = c.shape
    if hb1 > HB_MAX + 1:
        raise ValueError(f"half-bandwidth {hb1 - 1} above the kernel's HB_MAX = {HB_MAX}")
    inv_diag = 1.0 / c[0]
    Lrow = np.zeros((n, HB_MAX + 1))
    Lcol = np.zeros((n, HB_MAX + 1))
    for k in range(1, hb1):
        Lrow[k:, k] = c[k, :n - k] * inv_diag[k:]
        Lcol[:n - k, k] = c[k, :n - k] * inv_diag[:n - k]
    return Lrow, Lcol, inv_diag


# Half-bandwidth of the kernel's band solve. The track's is 2 n_e + 2 with a CLM foundation
# (n_e elements per bay: the foundation masses of neighbouring bays are one bay of DOFs
# apart), 5 for one element per bay, 4 without a foundation (track.half_bandwidth); 10 covers
# up to 4 elements per bay. A narrower band is padded with zeros: the extra multiply-adds are
# off the solve's critical path, so they cost little (2 el/bay: 1.6 µs per solve against
# 2.0 µs for the previous 6-wide kernel, which divided only column 1).
HB_MAX = 10


@njit(cache=True, fastmath={"contract"})
def band_solve_padded(Lrow, Lcol, inv_diag, b, xp):
    """Solve L Lᵀ x = b; x is returned in xp[HB_MAX : HB_MAX + n] (xp zero-padded by HB_MAX
    on each side); Lrow, Lcol (width HB_MAX + 1), inv_diag from band_factor_rows.

    With the rows divided by the diagonal, each unknown is x_i = b_i / L_ii − Σ_k L'_ik x_(i∓k):
    the older terms are summed first and the two newest last, so that each row waits on the
    previous unknown through one multiply-add only. The last HB_MAX unknowns are carried in
    registers."""
    n = b.shape[0]
    x1 = x2 = x3 = x4 = x5 = x6 = x7 = x8 = x9 = x10 = 0.0
    for i in range(n):
        s = b[i] * inv_diag[i] - (Lrow[i, 10] * x10 + Lrow[i, 9] * x9 + Lrow[i, 8] * x8 + Lrow[i, 7] * x7
                                  + Lrow[i, 6] * x6 + Lrow[i, 5] * x5 + Lrow[i, 4] * x4 + Lrow[i, 3] * x3)
        s -= Lrow[i, 2] * x2
        xn = s - Lrow[i, 1] * x1
        x10 = x9
        x9 = x8
        x8 = x7
        x7 = x6
        x6 = x5
        x5 = x4
        x4 = x3
        x3 = x2
        x2 = x1
        x1 = xn
        xp[HB_MAX + i] = xn
    x1 = x2 = x3 = x4 = x5 = x6 = x7 = x8 = x9 = x10 = 0.0
    for i in range(n - 1, -1, -1):
        s = xp[HB_MAX + i] * inv_diag[i] - (Lcol[i, 10] * x10 + Lcol[i, 9] * x9 + Lcol[i, 8] * x8 + Lcol[i, 7] * x7
                                            + Lcol[i, 6] * x6 + Lcol[i, 5] * x5 + Lcol[i, 4] * x4 + Lcol[i, 3] * x3)
        s -= Lcol[i, 2] * x2
        xn = s - Lcol[i, 1] * x1
        x10 = x9
        x9 = x8
        x8 = x7
        x7 = x6
        x6 = x5
        x5 = x4
        x4 = x3
        x3 = x2
        x2 = x1
        x1 = xn
        xp[HB_MAX + i] = xn


@njit(cache=True)
def band_inverse(Lrow, Lcol, inv_diag):
    """Dense (L Lᵀ)⁻¹ from the factor of band_factor_rows, column by column by
    band_solve_padded (about 3× faster than LAPACK's banded solve of the identity here), and
    its reach: the largest |i − j| of an entry above 1e-18 of the largest entry."""
    n = inv_diag.shape[0]
    out = np.empty((n, n))
    b = np.zeros(n)
    xp = np.zeros(n + 2 * HB_MAX)
    big = 0.0
    for j in range(n):
        b[j] = 1.0
        band_solve_padded(Lrow, Lcol, inv_diag, b, xp)
        b[j] = 0.0
        for i in range(n):
            x = xp[HB_MAX + i]
            out[i, j] = x
            if abs(x) > big:
                big = abs(x)
    reach = 0
    thr = 1e-18 * big
    for j in range(n):
        for i in range(n):
            if abs(out[i, j]) > thr and abs(i - j) > reach:
                reach = abs(i - j)
    return out, reach


@njit(cache=True)
def dia2_matvec(offsets, a, b, x, y, out):
    """out = A x + B y for A, B by diagonals (passage.diagonals: a[d, i] = A[i, i + offsets[d]],
    offsets increasing). Diagonal by diagonal on slices, so that every index is the loop's own
    and the loops vectorise; each row sums its terms from the leftmost column on."""
    n = out.shape[0]
    out[:] = 0.0
    for d in range(offsets.shape[0]):
        o = offsets[d]
        lo = max(0, -o)
        hi = min(n, n - o)
        ad = a[d, lo:hi]
        bd = b[d, lo:hi]
        xs = x[lo + o:hi + o]
        ys = y[lo + o:hi + o]
        os_ = out[lo:hi]
        for k in range(hi - lo):
            os_[k] += ad[k] * xs[k] + bd[k] * ys[k]


@njit(cache=True)
def _interp(x, x0, dx, tab, before, after):
    p = (x - x0) / dx
    if p <= 0.0:
        return before if p < 0.0 else tab[0]
    i = int(p)
    if i >= tab.shape[0] - 1:
        return after
    f = p - i
    return tab[i] * (1 - f) + tab[i + 1] * f


@njit(cache=True)
def _contact_force(a, h, k_h, d_guess):
    """Root of d − a + h K_H d^{3/2} = 0 (d > 0), or d = a <= 0 (loss of contact): the
    compression d [m] of a wheel whose free compression is a [m] behind the step flexibility
    h [m/N]. Safeguarded Newton on the bracket (0, a] from d_guess (the last compression);
    returns (force [N], compression [m], converged)."""
    if a <= 0.0:
        return 0.0, a, True
    lo = 0.0
    hi = a
    d = d_guess
    if d >= hi or d <= 0.0:
        d = hi
    for it in range(200):
        sq = np.sqrt(d)
        g = d - a + h * k_h * d * sq
        if g > 0.0:
            hi = d
        else:
            lo = d
        dn = d - g / (1.0 + 1.5 * h * k_h * sq)
        if abs(dn - d) <= 1e-16 + 1e-13 * d:
            # converged; tested before the bracket, as a step of less than one ulp lands on d,
            # the bracket's end (it used to send the iteration to bisect from there)
            return k_h * dn * np.sqrt(dn), dn, True
        if dn <= lo or dn >= hi:
            dn = 0.5 * (lo + hi)
            if abs(dn - d) <= 1e-16 + 1e-13 * d:
                return k_h * dn * np.sqrt(dn), dn, True
        d = dn
    return k_h * d * np.sqrt(d), d, False


@njit(cache=True, fastmath={"reassoc", "contract", "nsz"})
def run(fine_dt, step_sub, step_rate, speed, x_wheel0, window_x0, shift_enabled, shift_front_m, bay_m, dofs_per_bay,
        Lrow, Lcol, inv_diag, MC_off, Pu_dia, Qv_dia, Ainv_t, reach, resolve, pair_reach, rail_w, rail_t, le, n_elem, ei,
        block_w, Ainv_v, m_v, Cv_ptr, Cv_idx, Cv_val, grav_v, contact_dof, k_h,
        def_x0, def_dx, def_tab, def_after, def_scale, irr_x0, irr_dx, irr_tab,
        u_t, v_t, q_v, p_v, F, out_F, out_every, peak, tol_m, max_sweeps):
    """March the coupled system; returns (status, fine-step index, contact): status 0 ok,
    1 contact force did not converge, 2 Gauss–Seidel sweeps over the contacts did not.

    Units SI. Step n spans step_sub[n] fine steps of fine_dt [s] and uses the matrices of
    rate step_rate[n] (0: the fine step); per-rate matrices are stacked on the first axis:
    Lrow/Lcol/inv_diag (Cholesky factor of Â_t), Ainv_t (Â_t⁻¹), reach (DOF distance
    beyond which every entry of Â_t⁻¹ is below 1e-18 of its largest: skipped, exactly),
    resolve (per rate: add the contact forces by a second band solve rather than by rows
    of Â_t⁻¹, when these reach far), pair_reach (DOF distance beyond which the track
    coupling of two contacts is below 1e-10 of a contact's own flexibility: not computed),
    Ainv_v (Â_v⁻¹). MC_off, Pu_dia, Qv_dia: per rate, the track's known right-hand side
    P u_n + Q v_n by diagonals (passage.diagonals), P = (4/Δt)((2/Δt) M + C), Q = (4/Δt) M;
    m_v, Cv_*: vehicle mass (diagonal) and damping (CSR).
    The track is ``block_w.shape[1]`` uncoupled blocks of equal size and layout (1: one rail;
    2: the symmetric and antisymmetric parts of two rails, track.build_two_rails); rail_w,
    rail_t index the first block; contact j loads block b with the weight block_w[j, b].
    ``x_wheel0[j]`` absolute contact positions at t = 0 [m] (defect leading edge at 0);
    ``window_x0`` the track section's start [m]; ``F`` the contact forces at t = 0 [N].
    Contact j sees def_scale[j] times the defect's wheel-centre profile def_tab (sampled from
    def_x0 every def_dx [m]; 0 before, def_after after; scale 1 on a rail with the defect, 0
    on one without) plus the irregularity irr_tab. The state arrays (u_t, v_t, q_v, p_v, F) are advanced in place;
    out_F[:, i] receives F at fine sample (i + 1)·out_every (linear within a coarse step);
    peak the maxima.
    """
    n_t = u_t.shape[0]
    n_v = q_v.shape[0]
    nw = x_wheel0.shape[0]
    nbk = block_w.shape[1]
    nbs = n_t // nbk  # DOFs per block
    rhs = np.empty(n_t)
    hb = HB_MAX
    xp = np.zeros(n_t + 2 * hb)
    wq = np.empty(n_v)
    rhs_v = np.empty(n_v)
    s_v = np.empty(n_v)
    dof_prev = np.empty((nw, 4), np.int64)
    N_prev = np.empty((nw, 4))
    dof = np.empty((nw, 4), np.int64)
    Nc = np.empty((nw, 4))
    flex = np.empty(nw)
    dstar = np.empty(nw)
    H = np.empty((nw, nw))
    Fn = np.empty(nw)
    F_old = np.empty(nw)
    dlt = np.empty(nw)  # contact compressions [m], the Newton starting points
    for j in range(nw):
        dlt[j] = (F[j] / k_h) ** (2.0 / 3.0) if F[j] > 0.0 else 0.0
    x0w = window_x0
    for j in range(nw):
        xr = x_wheel0[j] - x0w
        e = min(max(int(np.floor(xr / le)), 0), n_elem - 1)
        dof_prev[j, 0] = rail_w[e]
        dof_prev[j, 1] = rail_t[e]
        dof_prev[j, 2] = rail_w[e + 1]
        dof_prev[j, 3] = rail_t[e + 1]
        xi = xr / le - e
        N_prev[j, 0] = 1 - 3 * xi * xi + 2 * xi ** 3
        N_prev[j, 1] = le * (xi - 2 * xi * xi + xi ** 3)
        N_prev[j, 2] = 3 * xi * xi - 2 * xi ** 3
        N_prev[j, 3] = le * (-xi * xi + xi ** 3)
    for j in range(nw):
        peak[j] = F[j]
    i_fine = 0
    i_out = 0
    for n in range(step_sub.shape[0]):
        nsub = step_sub[n]
        r = step_rate[n]
        dt = nsub * fine_dt
        a2 = 2.0 / dt
        t1 = (i_fine + nsub) * fine_dt
        # --- move the track section with the vehicle (each block by one bay) ----------
        if shift_enabled and x_wheel0[0] + speed * t1 - x0w > shift_front_m:
            for b in range(nbk):
                o = b * nbs
                for i in range(o, o + nbs - dofs_per_bay):
                    u_t[i] = u_t[i + dofs_per_bay]
                    v_t[i] = v_t[i + dofs_per_bay]
                for i in range(o + nbs - dofs_per_bay, o + nbs):
                    u_t[i] = 0.0
                    v_t[i] = 0.0
            x0w += bay_m
            for j in range(nw):
                for a in range(4):
                    dof_prev[j, a] -= dofs_per_bay
        # --- known right-hand sides ----------------------------------------------------
        a1 = 4.0 / dt
        dia2_matvec(MC_off, Pu_dia[r], Qv_dia[r], u_t, v_t, rhs)
        for j in range(nw):  # f_n on the rail: F_n N(x_n), downwards on the rail
            for b in range(nbk):
                fb = F[j] * block_w[j, b]
                for a in range(4):
                    rhs[dof_prev[j, a] + b * nbs] += fb * N_prev[j, a]
        band_solve_padded(Lrow[r], Lcol[r], inv_diag[r], rhs, xp)  # known part of u_{n+1} + u_n
        for i in range(n_v):
            rhs_v[i] = 2.0 * grav_v[i]
        for j in range(nw):
            rhs_v[contact_dof[j]] -= F[j]
        Avr = Ainv_v[r]
        for i in range(n_v):
            wq[i] = a1 * q_v[i]
        for i in range(n_v):
            acc = rhs_v[i] + a1 * m_v[i] * (a2 * q_v[i] + p_v[i])
            for p in range(Cv_ptr[i], Cv_ptr[i + 1]):
                acc += Cv_val[p] * wq[Cv_idx[p]]
            rhs_v[i] = acc
        for i in range(n_v):
            acc = 0.0
            for k in range(n_v):
                acc += Avr[i, k] * rhs_v[k]
            s_v[i] = acc
        # --- contact geometry at t_{n+1} ---------------------------------------------
        for j in range(nw):
            xa = x_wheel0[j] + speed * t1
            xr = xa - x0w
            e = min(max(int(np.floor(xr / le)), 0), n_elem - 1)
            xi = xr / le - e
            dof[j, 0] = rail_w[e]
            dof[j, 1] = rail_t[e]
            dof[j, 2] = rail_w[e + 1]
            dof[j, 3] = rail_t[e + 1]
            Nc[j, 0] = 1 - 3 * xi * xi + 2 * xi ** 3
            Nc[j, 1] = le * (xi - 2 * xi * xi + xi ** 3)
            Nc[j, 2] = 3 * xi * xi - 2 * xi ** 3
            Nc[j, 3] = le * (-xi * xi + xi ** 3)
            xb = xi * (1.0 - xi)
            flex[j] = xb * xb * xb * le ** 3 / (3.0 * ei)
            rr = 0.0
            if def_scale[j] != 0.0:
                rr = def_scale[j] * _interp(xa, def_x0, def_dx, def_tab, 0.0, def_after)
            if irr_tab.shape[0] > 1:
                rr += _interp(xa, irr_x0, irr_dx, irr_tab, irr_tab[0], irr_tab[irr_tab.shape[0] - 1])
            zr = 0.0
            for b in range(nbk):
                zb = 0.0
                for a in range(4):
                    d = dof[j, a] + b * nbs
                    zb += Nc[j, a] * (xp[hb + d] - u_t[d])
                zr += block_w[j, b] * zb
            cd = contact_dof[j]
            dstar[j] = (s_v[cd] - q_v[cd]) - zr + rr
        rch = reach[r]
        prch = pair_reach[r]
        for j in range(nw):
            for k in range(nw):
                if abs(dof[j, 0] - dof[k, 0]) > prch + 4:
                    H[j, k] = Ainv_v[r, contact_dof[j], contact_dof[k]]
                    continue
                g = 0.0
                if nbk == 1:  # the sum below without the block loop: ~2 % of a one-rail run
                    for a in range(4):
                        ga = 0.0
                        for c in range(4):
                            ga += Ainv_t[r, dof[j, a], dof[k, c]] * Nc[k, c]
                        g += Nc[j, a] * ga
                else:
                    for b in range(nbk):
                        o = b * nbs
                        gb = 0.0
                        for a in range(4):
                            ga = 0.0
                            for c in range(4):
                                ga += Ainv_t[r, dof[j, a] + o, dof[k, c] + o] * Nc[k, c]
                            gb += Nc[j, a] * ga
                        g += block_w[j, b] * block_w[k, b] * gb
                H[j, k] = g + Ainv_v[r, contact_dof[j], contact_dof[k]]
            H[j, j] += flex[j]
        # --- contact forces: Newton per contact inside Gauss–Seidel sweeps -----------
        for j in range(nw):
            Fn[j] = F[j]
        done = False
        worst = 0
        for sweep in range(max_sweeps):
            change = 0.0
            for j in range(nw):
                a = dstar[j]
                for k in range(nw):
                    if k != j:
                        a -= H[j, k] * Fn[k]
                fj, dj_new, ok = _contact_force(a, H[j, j], k_h, dlt[j])
                dlt[j] = dj_new
                if not ok or not np.isfinite(fj):
                    return 1, i_fine + nsub, j
                dj = abs(fj - Fn[j]) * H[j, j]
                if dj > change:
                    change = dj
                    worst = j
                Fn[j] = fj
            if change <= tol_m:
                done = True
                break
        if not done:
            return 2, i_fine + nsub, worst
        # --- update the states ----------------------------------------------------------
        if resolve[r]:  # far-reaching Â⁻¹ (coarse step): solve again with f_{n+1} added
            for j in range(nw):
                for b in range(nbk):
                    fb = Fn[j] * block_w[j, b]
                    for a in range(4):
                        rhs[dof[j, a] + b * nbs] += fb * Nc[j, a]
            band_solve_padded(Lrow[r], Lcol[r], inv_diag[r], rhs, xp)
        else:  # local Â⁻¹ (fine step): add the response to f_{n+1}, row by row
            At = Ainv_t[r]
            xs = xp[hb:hb + n_t]
            for j in range(nw):
                for b in range(nbk):
                    o = b * nbs
                    for a in range(4):
                        c = Fn[j] * block_w[j, b] * Nc[j, a]
                        if c != 0.0:
                            d = dof[j, a] + o
                            row = At[d]  # Â⁻¹ is symmetric: its row is the response
                            for i in range(max(o, d - rch), min(o + nbs, d + rch + 1)):
                                xs[i] += c * row[i]
        Av = Ainv_v[r]
        for j in range(nw):
            rowv = Av[contact_dof[j]]
            fj = Fn[j]
            for i in range(n_v):
                s_v[i] -= fj * rowv[i]
        for i in range(n_t):
            un = xp[hb + i] - u_t[i]
            v_t[i] = a2 * (un - u_t[i]) - v_t[i]
            u_t[i] = un
        for i in range(n_v):
            qn = s_v[i] - q_v[i]
            p_v[i] = a2 * (qn - q_v[i]) - p_v[i]
            q_v[i] = qn
        for j in range(nw):
            F_old[j] = F[j]
            F[j] = Fn[j]
            if Fn[j] > peak[j]:
                peak[j] = Fn[j]
            for a in range(4):
                dof_prev[j, a] = dof[j, a]
                N_prev[j, a] = Nc[j, a]
        for m in range(1, nsub + 1):
            if (i_fine + m) % out_every == 0 and i_out < out_F.shape[1]:
                w = m / nsub
                for j in range(nw):
                    out_F[j, i_out] = F_old[j] + (F[j] - F_old[j]) * w
                i_out += 1
        i_fine += nsub
    return 0, i_fine, -1
