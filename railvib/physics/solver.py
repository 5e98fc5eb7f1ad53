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
converge is reported with its time and wheel.

The track section moves with the vehicle: when the leading wheel has advanced one sleeper
bay, the state is shifted by one bay (the rear bay leaves, a bay at rest enters at the
front). The track is periodic, so this is exact as long as the section ends are at rest,
which the margins beyond the outer wheels ensure (tested against a fixed long track).
"""
from __future__ import annotations

import numpy as np
from numba import njit


class ConvergenceError(RuntimeError):
    """The contact iteration of one time step did not converge."""


@njit(cache=True)
def band_cholesky(ab):
    """In place: lower band storage ab[i - j, j] = A[i, j] (LAPACK) → L with A = L Lᵀ."""
    hb1, n = ab.shape
    for j in range(n):
        s = ab[0, j]
        for k in range(1, min(hb1, j + 1)):
            s -= ab[k, j - k] * ab[k, j - k]
        if s <= 0.0:
            return False
        d = np.sqrt(s)
        ab[0, j] = d
        for i in range(j + 1, min(n, j + hb1)):
            # L[i, j] = (A[i, j] - sum_k L[i, k] L[j, k]) / L[j, j]
            s = ab[i - j, j]
            for k in range(max(0, i - hb1 + 1), j):
                s -= ab[i - k, k] * ab[j - k, k]
            ab[i - j, j] = s / d
    return True


@njit(cache=True)
def band_solve(L, b, x):
    """Solve L Lᵀ x = b with L in lower band storage (x may alias b)."""
    hb1, n = L.shape
    for i in range(n):
        s = b[i]
        for k in range(1, min(hb1, i + 1)):
            s -= L[k, i - k] * x[i - k]
        x[i] = s / L[0, i]
    for i in range(n - 1, -1, -1):
        s = x[i]
        for k in range(1, min(hb1, n - i)):
            s -= L[k, i] * x[i + k]
        x[i] = s / L[0, i]


@njit(cache=True)
def band_matvec(ab, x, y, alpha):
    """y += alpha · A x for symmetric A in lower band storage ab[i - j, j] = A[i, j]."""
    hb1, n = ab.shape
    for i in range(n):
        s = ab[0, i] * x[i]
        for k in range(1, min(hb1, i + 1)):
            s += ab[k, i - k] * x[i - k]
        for k in range(1, min(hb1, n - i)):
            s += ab[k, i] * x[i + k]
        y[i] += alpha * s


@njit(cache=True)
def _hermite(xi, le, out):
    out[0] = 1 - 3 * xi * xi + 2 * xi ** 3
    out[1] = le * (xi - 2 * xi * xi + xi ** 3)
    out[2] = 3 * xi * xi - 2 * xi ** 3
    out[3] = le * (-xi * xi + xi ** 3)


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
def run(dt, n_steps, speed, x_wheel0, window_x0, shift_enabled, shift_front_m, bay_m, dofs_per_bay, elem_per_bay,
        L_t, M_t, C_t, Ainv_t, rail_w, rail_t, le, n_elem, ei,
        Ainv_v, M_v, C_v, grav_v, contact_dof, k_h,
        def_x0, def_dx, def_tab, def_after, irr_x0, irr_dx, irr_tab,
        u_t, v_t, q_v, p_v, F, out_F, out_every, tol_m, max_iter):
    """March n_steps; returns (status, step, wheel): status 0 ok, 1 contact did not converge.

    Units SI. ``x_wheel0[j]`` absolute wheel positions at t = 0 [m] (defect leading edge at
    0); ``window_x0`` absolute position of the track section's start [m]; ``F`` contact
    forces at t = 0 [N] (static equilibrium), updated in place like the state arrays.
    """
    n_t = u_t.shape[0]
    n_v = q_v.shape[0]
    nw = x_wheel0.shape[0]
    rhs = np.empty(n_t)
    s_t = np.empty(n_t)
    rhs_v = np.empty(n_v)
    s_v = np.empty(n_v)
    # previous-step load geometry (for f_n)
    el_prev = np.empty(nw, np.int64)
    N_prev = np.empty((nw, 4))
    el = np.empty(nw, np.int64)
    Nc = np.empty((nw, 4))
    flex = np.empty(nw)
    dstar = np.empty(nw)
    H = np.empty((nw, nw))
    delta = np.empty(nw)
    Fn = np.empty(nw)
    x0w = window_x0
    for j in range(nw):
        xr = x_wheel0[j] - x0w
        e = min(max(int(np.floor(xr / le)), 0), n_elem - 1)
        el_prev[j] = e
        _hermite(xr / le - e, le, N_prev[j])
    a1 = 4.0 / dt
    a2 = 2.0 / dt
    i_out = 0
    for n in range(n_steps):
        t1 = (n + 1) * dt
        # --- move the track section with the vehicle --------------------------------
        if shift_enabled and x_wheel0[0] + speed * t1 - x0w > shift_front_m:
            for i in range(n_t - dofs_per_bay):
                u_t[i] = u_t[i + dofs_per_bay]
                v_t[i] = v_t[i + dofs_per_bay]
            for i in range(n_t - dofs_per_bay, n_t):
                u_t[i] = 0.0
                v_t[i] = 0.0
            x0w += bay_m
            for j in range(nw):
                el_prev[j] -= elem_per_bay
        # --- known right-hand sides ----------------------------------------------------
        for i in range(n_t):
            rhs[i] = 0.0
            s_t[i] = a2 * u_t[i] + v_t[i]
        band_matvec(M_t, s_t, rhs, a1)
        band_matvec(C_t, u_t, rhs, a1)
        for j in range(nw):  # f_n on the rail: F_n N(x_n), downwards on the rail
            e = el_prev[j]
            if e >= 0:
                rhs[rail_w[e]] += F[j] * N_prev[j, 0]
                rhs[rail_t[e]] += F[j] * N_prev[j, 1]
                rhs[rail_w[e + 1]] += F[j] * N_prev[j, 2]
                rhs[rail_t[e + 1]] += F[j] * N_prev[j, 3]
        band_solve(L_t, rhs, s_t)  # s_t = known part of u_{n+1} + u_n
        for i in range(n_v):
            rhs_v[i] = 2.0 * grav_v[i]
        for j in range(nw):
            rhs_v[contact_dof[j]] -= F[j]
        for i in range(n_v):
            acc = 0.0
            for k in range(n_v):
                acc += (a1 * M_v[i, k]) * (a2 * q_v[k] + p_v[k]) + (a1 * C_v[i, k]) * q_v[k]
            rhs_v[i] += acc
        for i in range(n_v):
            acc = 0.0
            for k in range(n_v):
                acc += Ainv_v[i, k] * rhs_v[k]
            s_v[i] = acc
        # --- contact geometry at t_{n+1} ---------------------------------------------
        for j in range(nw):
            xa = x_wheel0[j] + speed * t1
            xr = xa - x0w
            e = min(max(int(np.floor(xr / le)), 0), n_elem - 1)
            xi = xr / le - e
            el[j] = e
            _hermite(xi, le, Nc[j])
            b = xi * (1.0 - xi)
            flex[j] = b * b * b * le ** 3 / (3.0 * ei)
            r = _interp(xa, def_x0, def_dx, def_tab, 0.0, def_after)
            if irr_tab.shape[0] > 1:
                r += _interp(xa, irr_x0, irr_dx, irr_tab, irr_tab[0], irr_tab[irr_tab.shape[0] - 1])
            d0 = rail_w[e]
            d1 = rail_t[e]
            d2 = rail_w[e + 1]
            d3 = rail_t[e + 1]
            zr = (Nc[j, 0] * (s_t[d0] - u_t[d0]) + Nc[j, 1] * (s_t[d1] - u_t[d1])
                  + Nc[j, 2] * (s_t[d2] - u_t[d2]) + Nc[j, 3] * (s_t[d3] - u_t[d3]))
            cd = contact_dof[j]
            zw = s_v[cd] - q_v[cd]
            dstar[j] = zw - zr + r
        for j in range(nw):
            for k in range(nw):
                g = 0.0
                for a in range(4):
                    ra = rail_w[el[j]] if a == 0 else (rail_t[el[j]] if a == 1 else (rail_w[el[j] + 1] if a == 2 else rail_t[el[j] + 1]))
                    for c in range(4):
                        rc = rail_w[el[k]] if c == 0 else (rail_t[el[k]] if c == 1 else (rail_w[el[k] + 1] if c == 2 else rail_t[el[k] + 1]))
                        g += Nc[j, a] * Ainv_t[ra, rc] * Nc[k, c]
                H[j, k] = g + Ainv_v[contact_dof[j], contact_dof[k]]
            H[j, j] += flex[j]
        # --- contact forces: Newton per wheel inside Gauss-Seidel sweeps -------------
        for j in range(nw):
            Fn[j] = F[j]
        converged = False
        for sweep in range(max_iter):
            change = 0.0
            for j in range(nw):
                a = dstar[j]
                for k in range(nw):
                    if k != j:
                        a -= H[j, k] * Fn[k]
                h = H[j, j]
                if a <= 0.0:
                    fj = 0.0
                else:
                    # root of g(d) = d - a + h K d^1.5 on (0, a]; g convex increasing
                    lo = 0.0
                    hi = a
                    d = (Fn[j] / k_h) ** (2.0 / 3.0) if Fn[j] > 0.0 else a
                    if d > hi or d <= 0.0:
                        d = hi
                    ok = False
                    for it in range(100):
                        sq = np.sqrt(d)
                        gval = d - a + h * k_h * d * sq
                        if gval > 0.0:
                            hi = d
                        else:
                            lo = d
                        dn = d - gval / (1.0 + 1.5 * h * k_h * sq)
                        if dn <= lo or dn >= hi:
                            dn = 0.5 * (lo + hi)
                        if abs(dn - d) <= 1e-16 + 1e-13 * d:
                            d = dn
                            ok = True
                            break
                        d = dn
                    if not ok:
                        return 1, n, j
                    fj = k_h * d * np.sqrt(d)
                dj = abs(fj - Fn[j]) * h
                if dj > change:
                    change = dj
                Fn[j] = fj
            if change <= tol_m:
                converged = True
                break
        if not converged:
            worst = 0
            return 1, n, worst
        # --- update states ------------------------------------------------------------
        for j in range(nw):
            fj = Fn[j]
            e = el[j]
            for a in range(4):
                ra = rail_w[e] if a == 0 else (rail_t[e] if a == 1 else (rail_w[e + 1] if a == 2 else rail_t[e + 1]))
                c = fj * Nc[j, a]
                if c != 0.0:
                    for i in range(n_t):
                        s_t[i] += c * Ainv_t[ra, i]  # symmetric: row access
            cd = contact_dof[j]
            for i in range(n_v):
                s_v[i] -= fj * Ainv_v[cd, i]  # symmetric
        for i in range(n_t):
            un = s_t[i] - u_t[i]
            v_t[i] = a2 * (un - u_t[i]) - v_t[i]
            u_t[i] = un
        for i in range(n_v):
            qn = s_v[i] - q_v[i]
            p_v[i] = a2 * (qn - q_v[i]) - p_v[i]
            q_v[i] = qn
        for j in range(nw):
            F[j] = Fn[j]
            el_prev[j] = el[j]
            for a in range(4):
                N_prev[j, a] = Nc[j, a]
        if (n + 1) % out_every == 0:
            for j in range(nw):
                out_F[j, i_out] = F[j]
            i_out += 1
    return 0, n_steps, -1
