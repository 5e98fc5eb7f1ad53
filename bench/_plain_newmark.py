"""The kernel's scheme written with plain numpy/scipy, for bench/simulate.py.

Newmark average acceleration in the trapezoidal form of railvib/physics/solver.py, on a
setup from ``railvib.physics.passage.prepare`` at ONE step (the fine step ``s.dt``
throughout; no multi-rate schedule), with the same implicit contact iteration: per step
the exact step flexibilities H_jk = N_jᵀ Â_t⁻¹ N_k + e_jᵀ Â_v⁻¹ e_k (+ the local rail
flexibility), then a safeguarded Newton per wheel inside Gauss–Seidel sweeps over the
wheels, to the same tolerance. What it does NOT have: numba (a Python loop over steps,
numpy vector operations), the banded Cholesky factor and the precomputed rows of Â_t⁻¹
(here scipy.sparse.linalg.splu of Â_t, and Â_t⁻¹ N by two triangular solves per step),
and the coarse steps away from the defect.
"""
from __future__ import annotations

import math

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from railvib.physics import solver


def table_value(x, x0, dx, tab, before, after):
    """The kernel's table interpolation (solver._interp), vectorised over x."""
    p = (np.asarray(x, dtype=float) - x0) / dx
    i = np.clip(np.floor(p).astype(np.int64), 0, len(tab) - 1)
    i1 = np.minimum(i + 1, len(tab) - 1)
    f = p - i
    out = tab[i] * (1 - f) + tab[i1] * f
    out = np.where(i >= len(tab) - 1, after, out)
    out = np.where(p == 0.0, tab[0], out)
    return np.where(p < 0.0, before, out)


def profile(s, x):
    """Rail surface seen by the wheels at absolute positions x [m]: defect (+ irregularity)."""
    dx0, ddx, dvals = s.def_tab
    r = table_value(x, dx0, ddx, np.asarray(dvals, dtype=float), 0.0, s.defect.final_height_m)
    ix0, idx, ivals = s.irr_tab
    ivals = np.asarray(ivals, dtype=float)
    if ivals.shape[0] > 1:
        r = r + table_value(x, ix0, idx, ivals, ivals[0], ivals[-1])
    return r


def geometry(s, x_rel):
    """Contact geometry of wheels at x_rel [m] from the section start, vectorised:
    dofs (n_w, 4), Hermite N (n_w, 4), local rail flexibility (n_w,) [m/N]."""
    tm = s.tm
    le = tm.element_length_m
    n_elem = tm.n_bays * s.trk.elements_per_bay
    e = np.clip(np.floor(x_rel / le).astype(np.int64), 0, n_elem - 1)
    xi = x_rel / le - e
    N = np.stack([1 - 3 * xi**2 + 2 * xi**3, le * (xi - 2 * xi**2 + xi**3), 3 * xi**2 - 2 * xi**3,
                  le * (-xi**2 + xi**3)], axis=1)
    dofs = np.stack([tm.rail_w[e], tm.rail_t[e], tm.rail_w[e + 1], tm.rail_t[e + 1]], axis=1)
    b = xi * (1 - xi)
    flex = b**3 * le**3 / (3 * s.trk.rail_bending_stiffness_n_m2)
    return dofs, N, flex


#: the kernel's safeguarded Newton for one wheel's Hertz contact, as plain Python (numba keeps the
#: undecorated function as ``py_func``): the same arithmetic, interpreted
contact_force = solver._contact_force.py_func


def run(s, *, tol_m=1e-13, max_sweeps=50):
    """March s.n_steps steps of s.dt; returns (time [s] (n+1,), forces [N] (n_w, n+1)),
    the initial (static) forces in column 0, like PassageResult.force_n."""
    tm, vm = s.tm, s.vm
    dt = float(s.dt)
    a1, a2 = 4.0 / dt, 2.0 / dt
    A = (tm.K + a2 * tm.C + (4.0 / dt**2) * tm.M).tocsc()
    lu = spla.splu(A)
    Mt, Ct = tm.M.tocsr(), tm.C.tocsr()
    mv = np.diag(vm.M).copy()
    if not np.allclose(np.diag(mv), vm.M):
        raise ValueError("expects a diagonal vehicle mass matrix (as the kernel)")
    Cv = sp.csr_matrix(vm.C)
    Av_inv = np.linalg.inv(vm.K + a2 * vm.C + (4.0 / dt**2) * vm.M)
    cd = np.asarray(vm.contact_dof, dtype=np.int64)
    Hv = Av_inv[np.ix_(cd, cd)]
    Av_cols = Av_inv[:, cd]
    grav2 = 2.0 * np.asarray(vm.gravity_n, dtype=float)
    k_h = float(s.k_h)
    x0 = np.asarray(s.x0, dtype=float)
    nw, nt = len(x0), tm.n_dof
    idx_w = np.arange(nw)
    u, v = s.u0.astype(float).copy(), np.zeros(nt)
    q, p = s.q0.astype(float).copy(), np.zeros(len(s.q0))
    F = s.F0.astype(float).copy()
    dlt = np.where(F > 0, (np.maximum(F, 0) / k_h) ** (2 / 3), 0.0)
    x0w = float(s.window_x0)
    dpb = int(tm.dofs_per_bay)
    dof_prev, N_prev, _ = geometry(s, x0 - x0w)
    out = np.empty((nw, s.n_steps + 1))
    out[:, 0] = F
    Nmat = np.zeros((nt, nw))
    for n in range(s.n_steps):
        t1 = (n + 1) * dt
        if s.shift and x0[0] + s.speed * t1 - x0w > s.shift_front_m:  # moving section: one bay on
            u = np.concatenate([u[dpb:], np.zeros(dpb)])
            v = np.concatenate([v[dpb:], np.zeros(dpb)])
            x0w += s.trk.sleeper_spacing_m
            dof_prev = dof_prev - dpb
        rhs = Mt @ (a1 * (a2 * u + v)) + Ct @ (a1 * u)
        np.add.at(rhs, dof_prev.ravel(), (N_prev * F[:, None]).ravel())  # f_n on the rail
        s_t = lu.solve(rhs)  # known part of u_{n+1} + u_n
        rhs_v = grav2 + a1 * mv * (a2 * q + p) + Cv @ (a1 * q)
        rhs_v[cd] -= F
        s_v = Av_inv @ rhs_v
        xa = x0 + s.speed * t1
        dofs, N, flex = geometry(s, xa - x0w)
        r = profile(s, xa)
        zr = np.einsum("ja,ja->j", N, s_t[dofs] - u[dofs])
        dstar = (s_v[cd] - q[cd]) - zr + r
        Nmat[:] = 0.0
        np.add.at(Nmat, (dofs.ravel(), np.repeat(idx_w, 4)), N.ravel())
        G = lu.solve(Nmat)  # Â_t⁻¹ N: the track's response to unit contact forces
        H = Nmat.T @ G + Hv
        H[idx_w, idx_w] += flex
        Hl = H.tolist()
        Fn = F.tolist()
        ds = dstar.tolist()
        dl = dlt.tolist()
        for _ in range(max_sweeps):  # Newton per wheel inside Gauss–Seidel sweeps
            change = 0.0
            for j in range(nw):
                row = Hl[j]
                a = ds[j] - sum(row[k] * Fn[k] for k in range(nw) if k != j)
                fj, dl[j], ok = contact_force(a, row[j], k_h, dl[j])
                if not ok or not math.isfinite(fj):
                    raise RuntimeError(f"contact force did not converge at t = {t1:.6f} s, wheel {j}")
                change = max(change, abs(fj - Fn[j]) * row[j])
                Fn[j] = fj
            if change <= tol_m:
                break
        else:
            raise RuntimeError(f"Gauss–Seidel sweeps did not converge at t = {t1:.6f} s")
        Fn = np.array(Fn)
        dlt = np.array(dl)
        s_t = s_t + G @ Fn
        s_v = s_v - Av_cols @ Fn
        un = s_t - u
        v = a2 * (un - u) - v
        u = un
        qn = s_v - q
        p = a2 * (qn - q) - p
        q = qn
        F = Fn
        dof_prev, N_prev = dofs, N
        out[:, n + 1] = F
    return np.arange(s.n_steps + 1) * dt, out
