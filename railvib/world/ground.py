"""The world's ground and building transfer: rail-seat forces along the track → receiver velocity.

Not the predictor's model: the predictor measures one point mobility at the defect (a drop-weight
test) and puts all the force there; this world applies every wheel's force where the wheel is.

**Rail seats.** A wheel load P at x on a rail reaches the ground through the sleepers at
x_i = x_defect + (i + ½)·d (the track file's spacing d; a joint between two sleepers). Rail seat i
carries P·w_i with w_i ∝ q(x_i − x), q(u) = e^{−|u|/L}(cos(|u|/L) + sin(|u|/L)) — the deflection
shape of a Winkler beam with characteristic length L = 1/β (``rail_spread_m``) — normalised so that
Σ_i w_i = 1 (static equilibrium). Sleepers exist (as sources) for |x_i − x_defect| ≤ ``source_half_length_m``;
a load entering or leaving that stretch is faded in/out by a cos² taper over ``entry_taper_m`` so the
truncated track does not start with a step.

**Sleeper footprint.** A sleeper (length b = 2.5 m) presses on the ground at five points across the
track, y_l = −1, −½, 0, ½, 1 m. A rail-seat load at y = ±gauge/2 (eccentricity e) gives the pressure of
a rigid beam on an elastic bed, p(y) ∝ 1 + 12 κ e y / b², clipped at 0 (the far end would lift) and
normalised: the near rail's load enters mostly on the near side, a load shared by both rails evenly.
κ (``footprint_eccentricity``, 0–1) is how much of the eccentricity survives the ballast: 1 a rigid
sleeper on an elastic bed, 0 a pressure spread evenly (then both rails have the same mobility).

**Propagation** from a rail seat to a receiver at distance r (dx, dy its offsets), displacement per
force [m/N], k = ω/c_R:

    vertical:   H_z = (1 − ν)/(2πG r) · √(1 + i k r/κ_z) · e^{−i k r} · e^{−ζ_m k r}
    horizontal: H_r = −(1 − 2ν)/(4πG r) · √(1 + i k r/κ_h) · e^{−i(π/2)·kr/(1 + kr)} · e^{−i k r} · e^{−ζ_m k r}

At k r → 0 these are Boussinesq's static surface displacements (vertical (1 − ν)/(2πGr), radial
−(1 − 2ν)/(4πGr), towards the load), so a slowly moving static wheel load gives the right quasi-static
bowl; at k r ≫ 1 they fall as r^−½ like a Rayleigh wave, with the far-field amplitude
A_R √(k/(2πr))/G for the vertical (κ_z from ``rayleigh_amplitude`` A_R) and ``horizontal_ratio`` times
that, 90° out of phase, for the radial component (κ_h). G = ρ c_s². The radial component splits into
x and y by dx/r, dy/r. Material damping: ζ_m (``material_damping_ratio``), α = ζ_m ω/c_R, zero-phase
(each arrival smeared symmetrically over ~ζ_m r/c_R). One wave speed (non-dispersive): a delay Δr/c_R
between receivers.

**Local filters** (per receiver location and axis), multiplying the propagation:

- surface layer of thickness H over stiffer ground: the transmissibility
  T(f) = (1 + 2iζ f/f_l) / (1 − (f/f_l)² + 2iζ f/f_l) at the quarter-wavelength resonance f_l = c_p/4H for
  the vertical and c_s/4H for the horizontal axes (their own damping);
- the track (rail, pads, sleepers on ballast) between rail head and ground: 1/(1 − (f/f_t)² + 2iζ_t f/f_t);
- ``foundation``: kinematic interaction of the footing, a first-order low-pass 1/(1 + i f/f_c);
- ``top_floor``: the foundation's motion through the floor mode (vertical) or the storey mode
  (horizontal), transmissibility as above.

Velocity = iω · displacement; z is positive upwards, so a downward (compressive) load gives
v_z = −iω H_z F.
"""
from __future__ import annotations

import math

import numpy as np

from railvib.world.config import SLEEPER_LENGTH_M, Receiver, WorldConfig

FOOTPRINT_Y_M = np.array([-1.0, -0.5, 0.0, 0.5, 1.0])   # where a sleeper presses on the ground [m]


def transmissibility(f, f0: float, zeta: float) -> np.ndarray:
    """Base-excitation transmissibility (1 + 2iζ f/f0)/(1 − (f/f0)² + 2iζ f/f0) [-]."""
    u = np.asarray(f, dtype=float) / f0
    return (1 + 2j * zeta * u) / (1 - u * u + 2j * zeta * u)


class Ground:
    """Transfer functions of one world (see the module docstring)."""

    def __init__(self, cfg: WorldConfig, sleeper_spacing_m: float):
        self.cfg = cfg
        nu = cfg.poisson_ratio
        self.c_r = cfg.rayleigh_speed_m_s
        self.shear_modulus_pa = cfg.density_kg_m3 * cfg.shear_wave_speed_m_s ** 2
        self.kappa_z = ((1 - nu) / (cfg.rayleigh_amplitude * math.sqrt(2 * math.pi))) ** 2
        self.kappa_h = self.kappa_z * ((1 - 2 * nu) / (2 * (1 - nu) * cfg.horizontal_ratio)) ** 2
        self.d = float(sleeper_spacing_m)
        self.x_defect = cfg.defect.x_m
        n_half = int(math.floor(cfg.source_half_length_m / self.d - 0.5))
        self.i_min = -n_half - 1                       # global index of the first source sleeper
        idx = np.arange(self.i_min, n_half + 1)
        self.source_x = self.x_defect + (idx + 0.5) * self.d   # [m]
        self.rail_y = np.array([+0.5 * cfg.gauge_m, -0.5 * cfg.gauge_m])  # near, far rail [m]
        self.k_spread = int(math.ceil(6 * cfg.rail_spread_m / self.d)) + 1
        self.footprint_y = FOOTPRINT_Y_M
        self.footprint = {}
        for rail, e in enumerate(self.rail_y):
            p = np.clip(1 + 12 * cfg.footprint_eccentricity * e * FOOTPRINT_Y_M / SLEEPER_LENGTH_M ** 2, 0.0, None)
            self.footprint[rail] = p / p.sum()

    # ------------------------------------------------------------------ sources
    @property
    def n_sources(self) -> int:
        return self.source_x.size

    def taper(self, x) -> np.ndarray:
        """Fraction of a load at x [m] that the modelled stretch of track feels (cos² fade at its ends)."""
        cfg = self.cfg
        u = np.abs(np.asarray(x, dtype=float) - self.x_defect)
        inner = cfg.source_half_length_m - cfg.entry_taper_m
        s = np.clip((u - inner) / cfg.entry_taper_m, 0.0, 1.0)
        return np.cos(0.5 * np.pi * s) ** 2

    def rail_seat_weights(self, x):
        """Loads at positions x [m] (n,) → (source index [n, K] (−1: not modelled), weight [n, K]);
        the weights of each load sum to 1 over the infinite sleeper grid."""
        x = np.atleast_1d(np.asarray(x, dtype=float))
        base = np.round((x - self.x_defect) / self.d - 0.5).astype(np.int64)
        o = np.arange(-self.k_spread, self.k_spread + 1)
        gi = base[:, None] + o[None, :]
        u = np.abs(self.x_defect + (gi + 0.5) * self.d - x[:, None]) / self.cfg.rail_spread_m
        q = np.exp(-u) * (np.cos(u) + np.sin(u))
        q /= q.sum(axis=1, keepdims=True)
        si = gi - self.i_min
        si = np.where((si >= 0) & (si < self.n_sources), si, -1)
        return si, q

    # ------------------------------------------------------------------ transfers
    def propagation(self, f, dx, dy):
        """Displacement per force [m/N] of the vertical and the x, y components at frequencies f [Hz]
        (n_f,) for source–receiver offsets dx, dy [m] (n_s,): three arrays [n_s, n_f]."""
        cfg = self.cfg
        nu, g = cfg.poisson_ratio, self.shear_modulus_pa
        dx = np.atleast_1d(np.asarray(dx, dtype=float))[:, None]
        dy = np.atleast_1d(np.asarray(dy, dtype=float))[:, None]
        r = np.hypot(dx, dy)
        kr = (2 * np.pi / self.c_r) * np.asarray(f, dtype=float)[None, :] * r
        common = np.exp(-(1j + cfg.material_damping_ratio) * kr)
        hz = (1 - nu) / (2 * np.pi * g * r) * np.sqrt(1 + 1j * kr / self.kappa_z) * common
        hr = -(1 - 2 * nu) / (4 * np.pi * g * r) * np.sqrt(1 + 1j * kr / self.kappa_h) \
            * np.exp(-0.5j * np.pi * kr / (1 + kr)) * common
        return hz, hr * (dx / r), hr * (dy / r)

    def local_filter(self, f, receiver: Receiver, axis: str) -> np.ndarray:
        """Layer, track and building filter of one receiver axis [-] at f [Hz]."""
        cfg = self.cfg
        f = np.asarray(f, dtype=float)
        fv, fh = cfg.layer_resonance_hz
        h = transmissibility(f, fv, cfg.layer_damping_vertical) if axis == "z" else \
            transmissibility(f, fh, cfg.layer_damping_horizontal)
        tf = cfg.track_filter
        u = f / tf.frequency_hz
        h = h / (1 - u * u + 2j * tf.damping * u)
        if receiver.location in ("foundation", "top_floor"):
            h = h / (1 + 1j * f / cfg.foundation_corner_hz)
        if receiver.location == "top_floor":
            m = cfg.floor_vertical if axis == "z" else cfg.floor_horizontal
            h = h * transmissibility(f, m.frequency_hz, m.damping)
        return h

    def rail_transfers(self, f, receiver: Receiver, sources=None) -> dict:
        """{rail: {axis: velocity per force [(m/s)/N], [n_s, n_f]}} from the rail seats ``sources``
        (indices, default all) of each rail (0 near, 1 far) to ``receiver``, through the sleeper
        footprint, at frequencies f [Hz]."""
        sx = self.source_x if sources is None else self.source_x[sources]
        f = np.asarray(f, dtype=float)
        acc = {rail: {"x": 0, "y": 0, "z": 0} for rail in self.footprint}
        for i, y_l in enumerate(self.footprint_y):
            ws = {rail: fp[i] for rail, fp in self.footprint.items() if fp[i] > 0}
            if not ws:
                continue
            hz, hx, hy = self.propagation(f, receiver.x_m - sx, np.full(sx.shape, receiver.y_m - y_l))
            for rail, w_l in ws.items():
                a = acc[rail]
                a["x"], a["y"], a["z"] = a["x"] + w_l * hx, a["y"] + w_l * hy, a["z"] - w_l * hz
        iw = 2j * np.pi * f[None, :]
        filt = {a: self.local_filter(f, receiver, a)[None, :] for a in receiver.axes}
        return {rail: {a: iw * acc[rail][a] * filt[a] for a in receiver.axes} for rail in acc}

    def point_mobility(self, f, receiver: Receiver, rail: int = 0, x_m: float | None = None) -> dict:
        """{axis: the transfer mobility [(m/s)/N] of a vertical force on the rail head at x_m
        (default: the defect) of ``rail``}: what a drop-weight test there measures."""
        x = self.x_defect if x_m is None else x_m
        si, w = self.rail_seat_weights([x])
        keep = si[0] >= 0
        m = self.rail_transfers(f, receiver, si[0][keep])[rail]
        return {a: (w[0][keep][:, None] * v).sum(axis=0) for a, v in m.items()}
