"""The world's wheel/rail forces from a formulation of their own: a moving Green's function contact on
the analytic track (not railvib.physics' finite elements and Newmark kernel).

The simulated world can take its forces from here (``line.force_model: green`` in a world file) so that
the loop (bench/loop.py) shows what a force model other than the predictor's costs. What is shared with
railvib.physics is input data only: the vehicle and track files, the defect's surface
(``Defect.segments``), the Hertz constant's formula and the AAR profile generator. Everything else is
written here from its equations:

* **Track**: the rail an Euler–Bernoulli beam on a continuous (smeared) support: per support, the pad
  (k_p + iωc_p) over the sleeper mass, the ballast over the foundation mass, the subgrade under it, the
  foundation masses coupled by shear springs k_w (+iωc_w) between neighbours (the lattice's
  2 k_w (1 − cos κd) in the wavenumber domain); all per support divided by the spacing d. The point
  receptance α_r(ω) = (1/π) ∫₀^∞ dκ / (EI κ⁴ − m ω² + K(κ, ω)/d), by quadrature below
  :data:`COUPLED_BELOW_HZ` and in closed form above it (the coupling then no longer reaches the rail:
  K without it, α_r = 1/(2√2 EI a³), a⁴ = (K/d − mω²)/EI). Its impulse response h(t) (the causal
  inverse of Re α_r), truncated at :data:`TRACK_MEMORY_S`, is the rail's Green's function at the
  contact: a load moving at V ≪ the track's critical speed (≥ 260 m/s) sees the stationary one. No
  discrete supports (no sleeper-passing excitation), no interaction of the wheels through the rail.
* **Vehicle**: per wheel a chain from the contact up (tyre, rubber, wheel centre, primary, bogie
  share, secondary, car share; masses, stiffnesses and dampings of the vehicle file shared out over
  the wheels under them), integrated by the trapezoidal rule (Newmark average acceleration) in the
  dynamic variables; every wheel carries the vehicle's weight over its wheels.
* **Contact**: Hertz, F = K_H δ^{3/2} (0 when δ ≤ 0), δ = δ₀ + r(x) − u_wheel − u_rail with
  u_rail = ∫ h(τ) ΔF(t − τ) dτ; r the profile seen by a rigid circle of the wheel radius (its
  envelope, computed here) over the defect. One scalar Newton solve a step (10 µs), in numba.
* **Roughness** (the world's AAR profile) by linear receptance coupling in the frequency domain,
  ΔF = r / (α_w + α_r + 1/k_c), added to the impact's forces (superposition: the profile's forces are
  a few per cent of the static load).

:func:`green_passage` returns a railvib.physics PassageResult (the container the world reads).
"""
from __future__ import annotations

import functools
import math

import numpy as np
from numba import njit
from scipy import fft as sfft

from railvib.physics.contact import hertz_constant_zhai
from railvib.physics.defects import Defect
from railvib.physics.passage import PassageResult
from railvib.physics.track import Track
from railvib.physics.vehicle import G_M_S2, Vehicle

DT_S = 2e-5                 # the contact's time step [s]
TRACK_MEMORY_S = 0.04       # the rail's Green's function kept this long [s] (tapered over its last quarter; h is down to 3e-4 of its peak at 30 ms)
COUPLED_BELOW_HZ = 400.0    # the foundation's shear coupling taken into account below this [Hz]
OUTPUT_RATE_HZ = 10000.0    # the forces returned at this rate [Hz]
POST_IMPACT_S = 0.35        # simulated after the wheel has left the defect [s]


# ---------------------------------------------------------------------------------------------- track
def _support_stiffness(track: Track, w, coupling=0.0):
    """Dynamic stiffness [N/m] of one support seen from the rail (pad, sleeper, ballast, foundation,
    subgrade); ``coupling`` the foundation's shear-coupling factor 2 (1 − cos κd) (array or 0)."""
    iw = 1j * w
    kp = track.pad_stiffness_n_m + iw * track.pad_damping_n_s_m
    kb = track.ballast_stiffness_n_m + iw * track.ballast_damping_n_s_m
    f = track.foundation
    if f is None:
        below = kb
    else:
        zf = (f.stiffness_n_m + iw * f.damping_n_s_m - f.mass_kg * w * w
              + coupling * (f.coupling_stiffness_n_m + iw * f.coupling_damping_n_s_m))
        below = kb * zf / (kb + zf)
    zs = -track.sleeper_mass_kg * w * w + below
    return kp * zs / (kp + zs)


def _closed_form(track: Track, w):
    """α_r [m/N] without the foundation's shear coupling: 1/(2√2 EI a³), a⁴ = (K/d − mω²)/EI."""
    ei = track.rail_bending_stiffness_n_m2
    k = _support_stiffness(track, w) / track.sleeper_spacing_m - track.rail_mass_kg_m * w * w
    a = (k / ei + 0j) ** 0.25
    return 1.0 / (2.0 * math.sqrt(2.0) * ei * a ** 3)


def _coupled(track: Track, w, n_theta: int = 6000):
    """α_r [m/N] with the shear coupling: (1/π) ∫₀^∞ dκ / D(κ, ω) with κ = κ_s tan θ (trapezoid in θ)."""
    ei, d = track.rail_bending_stiffness_n_m2, track.sleeper_spacing_m
    k0 = abs(_support_stiffness(track, 0.0)) / d
    ks = (k0 / ei) ** 0.25
    th = (np.arange(n_theta) + 0.5) * (0.5 * np.pi / n_theta)
    kap = ks * np.tan(th)
    jac = ks / np.cos(th) ** 2
    out = np.empty(len(w), dtype=complex)
    for i, wi in enumerate(w):
        c = 2.0 * (1.0 - np.cos(kap * d))
        D = ei * kap ** 4 - track.rail_mass_kg_m * wi * wi + _support_stiffness(track, wi, c) / d
        out[i] = np.sum(jac / D) * (0.5 * np.pi / n_theta) / np.pi
    return out


def track_receptance(track: Track, f_hz) -> np.ndarray:
    """Point receptance of the analytic track [m/N] at f_hz [Hz] (module docstring)."""
    f = np.atleast_1d(np.asarray(f_hz, dtype=float))
    w = 2 * np.pi * f
    out = _closed_form(track, w)
    if track.foundation is not None:
        low = f < COUPLED_BELOW_HZ
        if low.any():
            out[low] = _coupled(track, w[low])
    return out


@functools.lru_cache(maxsize=8)
def _receptance_table(track: Track):
    """α_r on 0–2 kHz (1 Hz steps to 400 Hz, 10 Hz above), for interpolation."""
    f = np.concatenate([np.arange(0.0, COUPLED_BELOW_HZ, 1.0), np.arange(COUPLED_BELOW_HZ, 2000.0 + 1, 10.0)])
    return f, track_receptance(track, f)


@functools.lru_cache(maxsize=8)
def track_green(track: Track, dt_s: float = DT_S, memory_s: float = TRACK_MEMORY_S) -> np.ndarray:
    """Weights w_k = dt · h(k dt) [m/N] of the rail's Green's function at the contact, k = 0..M−1:
    h(t) = (2/π) ∫₀^∞ Re α_r(ω) cos ωt dω for t > 0 (a causal response from its real part), on a
    grid of 2 Hz to 1/(2 dt), tapered to 0 over the last quarter of ``memory_s``."""
    n = 2 * int(round(1.0 / (2.0 * dt_s * 2.0)))            # Δf = 2 Hz: a period of 0.5 s
    f = np.arange(n // 2 + 1) / (n * dt_s)
    # the coupled quadrature on a coarse grid (smooth below COUPLED_BELOW_HZ), interpolated
    alpha = _closed_form(track, 2 * np.pi * f)
    if track.foundation is not None:
        fc = np.linspace(0.0, COUPLED_BELOW_HZ, 801)
        ac = _coupled(track, 2 * np.pi * fc)
        low = f < COUPLED_BELOW_HZ
        alpha[low] = np.interp(f[low], fc, ac.real) + 1j * np.interp(f[low], fc, ac.imag)
    h_even = sfft.irfft(alpha.real, n) / dt_s               # (h(t) + h(−t)) / 2 [m/(N s)]
    m = int(round(memory_s / dt_s))
    h = 2.0 * h_even[:m]
    h[0] = h_even[0]
    q = m // 4
    h[m - q:] *= 0.5 * (1 + np.cos(np.pi * np.arange(q) / q))
    return h * dt_s


# -------------------------------------------------------------------------------------------- vehicle
def wheel_chains(veh: Vehicle) -> list[dict]:
    """Per wheelset, one wheel's chain from the contact up: {"masses" [kg], "springs" [(k [N/m],
    c [N s/m])] (between masses i and i+1), "static_load_n"}; the vehicle's weight shared equally
    over its wheels (the car bodies' shares made up to it)."""
    n_wheels = 2 * len(veh.wheelsets)
    p0 = veh.total_mass_kg * G_M_S2 / n_wheels
    bodies = {b.name: b for b in veh.bodies}
    wheelset_names = {w.name for w in veh.wheelsets}
    out = []
    for w in veh.wheelsets:
        masses, springs = [], []
        if w.resilient is not None:
            masses.append(w.resilient.tyre_mass_kg / 2)
            springs.append((w.resilient.stiffness_n_m / 2, w.resilient.damping_n_s_m / 2))
        masses.append(w.mass_kg / 2)
        prim = next((s for s in veh.suspensions if s.lower == w.name or s.upper == w.name), None)
        if prim is not None:
            bogie = prim.upper if prim.lower == w.name else prim.lower
            under = [s for s in veh.suspensions if bogie in (s.upper, s.lower)
                     and ({s.upper, s.lower} - {bogie}) <= wheelset_names]
            nb = 2 * max(len(under), 1)            # wheels under the bogie
            springs.append((prim.stiffness_n_m / 2, prim.damping_n_s_m / 2))
            masses.append(bodies[bogie].mass_kg / nb)
            sec = [s for s in veh.suspensions if bogie in (s.upper, s.lower) and s not in under]
            if sec:
                k2 = sum(s.stiffness_n_m for s in sec) / nb
                c2 = sum(s.damping_n_s_m for s in sec) / nb
                springs.append((k2, c2))
                masses.append(max(p0 / G_M_S2 - sum(masses), 1.0))      # the car's share: the load made up
            else:
                masses[-1] = max(p0 / G_M_S2 - sum(masses[:-1]), masses[-1])
        out.append({"name": w.name, "masses": masses, "springs": springs, "static_load_n": p0})
    return out


def chain_receptance(chain: dict, w) -> np.ndarray:
    """Receptance [m/N] of a wheel chain at its contact mass (upward displacement per upward force)."""
    w = np.asarray(w, dtype=float)
    z = -chain["masses"][-1] * w * w + 0j
    for m, (k, c) in zip(chain["masses"][-2::-1], chain["springs"][::-1]):
        ks = k + 1j * w * c
        z = -m * w * w + ks * z / (ks + z)
    with np.errstate(divide="ignore", invalid="ignore"):
        return 1.0 / z


def _chain_matrices(chain: dict):
    m = np.array(chain["masses"], dtype=float)
    n = m.size
    K = np.zeros((n, n))
    C = np.zeros((n, n))
    for i, (k, c) in enumerate(chain["springs"]):
        for A, v in ((K, k), (C, c)):
            A[i, i] += v
            A[i + 1, i + 1] += v
            A[i, i + 1] -= v
            A[i + 1, i] -= v
    return np.diag(m), C, K


# -------------------------------------------------------------------------------------------- contact
def envelope(x_m, defect: Defect, radius_m: float) -> np.ndarray:
    """The surface [m, up] a rigid wheel of radius R rolling over the defect follows (the highest point
    of the circle's lower arc over the surface under it), at wheel positions x_m [m]: computed on a
    grid over the defect and its reach √(2 R Δh), the surface itself elsewhere."""
    x = np.asarray(x_m, dtype=float)
    segs = defect.segments()
    breaks = [b for s0, _y0, s1, _y1 in segs for b in (s0, s1) if abs(b) < 5.0]
    if not breaks:
        return _surface(x, defect)
    heights = [y for _s0, y0, _s1, y1 in segs for y in (y0, y1)]
    reach = math.sqrt(2 * radius_m * max(max(heights) - min(heights), 1e-6)) + 1e-3
    lo, hi = min(breaks) - 2 * reach, max(breaks) + 2 * reach
    dx = 2e-5 if hi - lo < 0.5 else 1e-4
    s = np.arange(lo - reach, hi + reach + dx, dx)
    y = _surface(s, defect)
    win = int(math.ceil(reach / dx))
    grid = np.arange(lo, hi + dx, dx)
    gi = np.round((grid - s[0]) / dx).astype(int)
    best = np.full(grid.shape, -np.inf)
    for j in range(-win, win + 1):
        dxs = j * dx
        best = np.maximum(best, y[np.clip(gi + j, 0, s.size - 1)] + math.sqrt(radius_m ** 2 - dxs * dxs) - radius_m)
    out = _surface(x, defect)
    inside = (x >= lo) & (x <= hi)
    out[inside] = np.interp(x[inside], grid, best)
    return out


def _surface(s, defect: Defect) -> np.ndarray:
    """The rail surface [m] of the defect's straight segments at s [m] (0 before, its final height after)."""
    y = np.zeros_like(s)
    segs = defect.segments()
    for s0, y0, s1, y1 in segs:
        inside = (s >= s0) & (s <= s1)
        y[inside] = y0 + (y1 - y0) * (s[inside] - s0) / (s1 - s0)
    y[s > segs[-1][2]] = segs[-1][3]
    return y


@njit(cache=True)
def _march(r, green, A_inv, M, C, K, dt, k_h, delta0, p0):  # pragma: no cover - compiled
    """ΔF [N] a step: the wheel chain by the trapezoidal rule, the rail by the Green's function."""
    n = r.size
    nd = M.shape[0]
    mem = green.size
    dF = np.zeros(n)
    u = np.zeros(nd)
    v = np.zeros(nd)
    a = np.zeros(nd)
    for i in range(1, n):
        # rail: the history of the force (green[0] = dt h(0) = 0 for a beam: explicit)
        ur = 0.0
        top = min(i, mem)
        for k in range(1, top):
            ur += green[k] * dF[i - k]
        # wheel: Newmark average acceleration, u_new = base + A_inv[:, 0] * dF_new (force on mass 0)
        rhs = M @ (4.0 / dt ** 2 * u + 4.0 / dt * v + a) + C @ (2.0 / dt * u + v)
        base = A_inv @ rhs
        flex = A_inv[0, 0]
        # contact: F = k_h (delta0 + r - u0 - ur)^1.5, F = p0 + dF; Newton on dF
        x = dF[i - 1]
        for _ in range(30):
            d = delta0 + r[i] - (base[0] + flex * x) - ur - green[0] * x
            if d > 0:
                f = k_h * d ** 1.5 - p0
                df = -1.5 * k_h * d ** 0.5 * (flex + green[0]) - 1.0
            else:
                f = -p0
                df = -1.0
            g = f - x
            step = -g / df
            x += step
            if abs(step) < 1e-6:
                break
        dF[i] = x
        un = base.copy()
        un[0] += flex * x
        an = 4.0 / dt ** 2 * (un - u) - 4.0 / dt * v - a
        v = v + 0.5 * dt * (a + an)
        u = un
        a = an
    return dF


def impact_forces(chain: dict, track: Track, r: np.ndarray, k_h: float, dt_s: float = DT_S) -> np.ndarray:
    """ΔF [N] of one wheel over the profile r [m] sampled every dt_s [s] along its path, from static
    equilibrium (r[0] should be 0)."""
    M, C, K = _chain_matrices(chain)
    A = 4.0 / dt_s ** 2 * M + 2.0 / dt_s * C + K
    p0 = chain["static_load_n"]
    delta0 = (p0 / k_h) ** (2.0 / 3.0)
    return _march(np.ascontiguousarray(r, dtype=float), track_green(track, dt_s), np.linalg.inv(A), M, C, K,
                  dt_s, k_h, delta0, p0)


# -------------------------------------------------------------------------------------------- passage
def green_passage(vehicle: Vehicle, track: Track, defect: Defect | None, speed_m_s: float, *, lead_in_s: float,
                  run_out_s: float, irregularity=None, fs_out_hz: float = OUTPUT_RATE_HZ) -> PassageResult:
    """The forces of a passage (rows per wheelset, one wheel on one rail each, both rails alike):
    the leading wheelset reaches the defect at ``lead_in_s`` [s]; ``irregularity`` a function of the
    rail coordinate x [m] → the profile [m, up] (or None)."""
    v = float(speed_m_s)
    k_h = vehicle.hertz_constant_n_m1p5 or hertz_constant_zhai(vehicle.wheel_radius_m)
    chains = wheel_chains(vehicle)
    offsets = vehicle.wheelset_offsets_m
    duration = lead_in_s + (offsets[-1] + (defect.extent_m if defect else 0.0)) / v + run_out_s
    dt_out = 1.0 / fs_out_hz
    n_out = int(round(duration / dt_out)) + 1
    t_out = np.arange(n_out) * dt_out
    rows = np.tile(np.array([c["static_load_n"] for c in chains])[:, None], (1, n_out))
    impact_t = lead_in_s + offsets / v
    done: dict = {}                       # wheels with the same chain hit the defect alike
    for i, c in enumerate(chains):
        if defect is not None and defect.kind != "none":
            # the wheel from just before the defect's reach to POST_IMPACT_S after its end
            x0, x1 = -0.05, defect.extent_m + 0.05     # the envelope of a ≤ 50 mm defect reaches ≤ 25 mm
            n = int(math.ceil(((x1 - x0) / v + POST_IMPACT_S) / DT_S)) + 1
            x = x0 + v * DT_S * np.arange(n)
            r = envelope(x, defect, vehicle.wheel_radius_m) - envelope(np.array([x0]), defect,
                                                                       vehicle.wheel_radius_m)[0]
            key = (tuple(c["masses"]), tuple(c["springs"]), c["static_load_n"])
            if key not in done:
                done[key] = impact_forces(c, track, r, k_h)
            dF = done[key]
            t_imp = impact_t[i] + x / v
            # after the defect the rail is at the final height: the static load again
            keep = (t_out >= t_imp[0]) & (t_out <= t_imp[-1])
            rows[i, keep] += np.interp(t_out[keep], t_imp, dF)
        if irregularity is not None:
            # the profile's forces (wavelengths ≥ 1 m: below 30 Hz at 100 km/h) at 1 kHz, interpolated
            t_r = np.arange(0.0, t_out[-1] + 1e-3, 1e-3)
            f_r = rough_forces(c, track, irregularity(v * (t_r - impact_t[i])), 1000.0, k_h)
            rows[i] += np.interp(t_out, t_r, f_r)
    peak = rows.max(axis=1)
    return PassageResult(t_out, rows, impact_t, peak, np.array([c["static_load_n"] for c in chains]),
                         [c["name"] for c in chains], fs_out_hz, DT_S, v, vehicle.name + " (Green's function)",
                         track.name, defect, contacts_per_row=2)


def rough_forces(chain: dict, track: Track, r: np.ndarray, fs_hz: float, k_h: float) -> np.ndarray:
    """ΔF [N] of the profile r [m] along a wheel's path sampled at fs_hz, linear receptance coupling:
    ΔF(ω) = r(ω) / (α_w + α_r + 1/k_c), k_c Hertz linearised at the static load."""
    n = r.size
    nf = sfft.next_fast_len(2 * n, real=True)
    f = sfft.rfftfreq(nf, 1.0 / fs_hz)
    w = 2 * np.pi * f
    p0 = chain["static_load_n"]
    k_c = 1.5 * k_h ** (2.0 / 3.0) * p0 ** (1.0 / 3.0)
    a_w = chain_receptance(chain, w)
    a_w[0] = np.inf                       # the free vehicle follows a constant height
    fg, ag = _receptance_table(track)
    fc = np.minimum(f, fg[-1])
    ar = np.interp(fc, fg, ag.real) + 1j * np.interp(fc, fg, ag.imag)
    with np.errstate(invalid="ignore"):
        gain = np.where(np.isfinite(a_w), 1.0 / (a_w + ar + 1.0 / k_c), 0.0)
    # the record padded by its last value, then a slow cosine back to its first: no step for the
    # circular convolution to wrap onto the start (the vehicle follows a slow change without force)
    pad = nf - n
    hold = pad // 2
    ramp = 0.5 * (1 - np.cos(np.pi * np.arange(pad - hold) / max(pad - hold, 1)))
    rr = np.concatenate([r, np.full(hold, r[-1]), r[-1] + (r[0] - r[-1]) * ramp])
    return sfft.irfft(sfft.rfft(rr) * gain, nf)[:n]
