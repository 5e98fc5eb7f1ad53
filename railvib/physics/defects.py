"""Local rail defects seen through the wheel, and AAR random irregularity.

A defect is a rail-surface height profile y(s) [m, upwards] along the rail coordinate s [m].
The wheel (radius R) cannot follow sharp edges: its centre follows the envelope

    r(x) = max over s of [ y(s) + sqrt(R² − (s − x)²) − R ],   |s − x| ≤ R,

the height of the lowest wheel centre (minus R) at wheel position x that does not
penetrate the rail. For a step of height h this is seed 000 eq. (4)–(5) and seed 002
eq. (7): contact with the edge starts l0 = sqrt(h (2R − h)) before it and the centre then
follows a circular arc; the fall from an edge is its mirror image. A gap of length l
(negative pulse) lets the wheel sink only R − sqrt(R² − (l/2)²) ≈ l²/(8R).

Shapes of seed 001 figure 3 (origin s = 0 at the leading edge of the defect, height h,
length l), and seed 000's joint:

* ``ramp``: the surface rises linearly by h over l and stays at h;
* ``step_up``: a step of +h at s = 0 (length unused);
* ``step_down``: a step of −h at s = 0 (length unused);
* ``pulse``: a raised rectangle h × l (e.g. a joint with a proud rail end);
* ``negative_pulse``: a rectangular gap of depth h and length l;
* ``rectangular_joint``: seed 000's crushed insulated joint, a rectangle the wheel climbs
  and falls from symmetrically (eq. 4–5), default h = 1 mm, l = 6 mm (same shape as pulse);
* ``dipped_joint``: a V-shaped dip of depth h over the length l, the joint at its bottom
  (s = l/2): the rail falls with slope 2h/l and rises again, a total dip angle
  2α = 4h/l (Jenkins et al. 1974; e.g. h = 5 mm over l = 4 m: 2α = 5 mrad).
"""
from __future__ import annotations

import dataclasses

import numpy as np

DEFECT_TYPES = ("ramp", "step_up", "step_down", "pulse", "negative_pulse", "rectangular_joint", "dipped_joint", "none")
_NEEDS_LENGTH = {"ramp", "pulse", "negative_pulse", "rectangular_joint", "dipped_joint"}
# The rails a defect can be on: both (the same defect on both rails at the same position: the
# half-vehicle model, exact by symmetry) or one of the two rails (the two-rail model). Left
# and right as seen facing the direction of travel.
DEFECT_RAILS = ("both", "left", "right")


@dataclasses.dataclass(frozen=True)
class Defect:
    """A local defect: ``kind`` one of DEFECT_TYPES, ``height_m`` [m] > 0, ``length_m`` [m]
    (ignored for the steps), ``rails`` one of DEFECT_RAILS (default "both"). Its leading
    edge is at rail coordinate 0."""
    kind: str
    height_m: float = 1e-3
    length_m: float = 5e-3
    rails: str = "both"

    def __post_init__(self):
        if self.kind not in DEFECT_TYPES:
            raise ValueError(f"unknown defect type {self.kind!r}: expected one of {', '.join(DEFECT_TYPES)}")
        if self.rails not in DEFECT_RAILS:
            raise ValueError(f"defect rails must be a rail of the track, one of {', '.join(DEFECT_RAILS)}; "
                             f"got {self.rails!r}")
        if self.kind != "none":
            if not (np.isfinite(self.height_m) and 0 < self.height_m <= 0.05):
                raise ValueError(f"defect height must be in (0, 50 mm], got {self.height_m * 1e3:g} mm")
            if self.kind in _NEEDS_LENGTH and not (np.isfinite(self.length_m) and self.length_m > 0):
                raise ValueError(f"defect length must be > 0, got {self.length_m * 1e3:g} mm")

    @property
    def extent_m(self) -> float:
        """Length of rail the defect occupies [m] (0 for a step)."""
        return self.length_m if self.kind in _NEEDS_LENGTH else 0.0

    @property
    def final_height_m(self) -> float:
        """Surface height after the defect [m]."""
        return {"ramp": self.height_m, "step_up": self.height_m, "step_down": -self.height_m}.get(self.kind, 0.0)

    def segments(self) -> list[tuple[float, float, float, float]]:
        """The surface as straight segments (s0, y0, s1, y1) [m] covering the defect; outside
        them the surface is 0 before and ``final_height_m`` after."""
        h, l = self.height_m, self.length_m
        big = 10.0
        if self.kind == "none":
            return [(-big, 0.0, big, 0.0)]
        if self.kind == "ramp":
            return [(-big, 0.0, 0.0, 0.0), (0.0, 0.0, l, h), (l, h, big, h)]
        if self.kind == "step_up":
            return [(-big, 0.0, 0.0, 0.0), (0.0, h, big, h)]
        if self.kind == "step_down":
            return [(-big, 0.0, 0.0, 0.0), (0.0, -h, big, -h)]
        if self.kind in ("pulse", "rectangular_joint"):
            return [(-big, 0.0, 0.0, 0.0), (0.0, h, l, h), (l, 0.0, big, 0.0)]
        if self.kind == "dipped_joint":
            return [(-big, 0.0, 0.0, 0.0), (0.0, 0.0, l / 2, -h), (l / 2, -h, l, 0.0), (l, 0.0, big, 0.0)]
        # negative pulse: a gap of depth h
        return [(-big, 0.0, 0.0, 0.0), (0.0, -h, l, -h), (l, 0.0, big, 0.0)]


#: the length [mm] a defect type is given when none is (railvib simulate, predict): 6 for a rectangular
#: joint (seed 000), 4000 for a dipped joint (2α = 1 mrad per mm of depth), else 5
DEFAULT_LENGTH_MM = {"rectangular_joint": 6.0, "dipped_joint": 4000.0}


def default_length_mm(kind: str) -> float:
    """The default length [mm] of a defect type (:data:`DEFAULT_LENGTH_MM`, else 5 mm)."""
    return DEFAULT_LENGTH_MM.get(kind, 5.0)


def wheel_envelope(x_m, defect: Defect, radius_m: float) -> np.ndarray:
    """Height [m, upwards] of the wheel-centre path minus R at wheel positions x_m [m]: the
    defect seen through a wheel of radius radius_m (module docstring)."""
    x = np.asarray(x_m, dtype=float)
    R = radius_m
    best = np.full(x.shape, -np.inf)
    for s0, y0, s1, y1 in defect.segments():
        m = (y1 - y0) / (s1 - s0)
        # tangent point of the circle on the segment's line, clipped to the segment
        s = np.clip(x + R * m / np.sqrt(1 + m * m), s0, s1)
        dx = s - x
        ok = np.abs(dx) <= R
        y = y0 + m * (s - s0) + np.sqrt(np.maximum(R * R - dx * dx, 0.0)) - R
        best = np.where(ok, np.maximum(best, y), best)
    return best


def defect_table(defect: Defect, radius_m: float, spacing_m: float = 2e-5):
    """The envelope sampled for linear interpolation: (x0 [m], dx [m], values [m]); outside
    the table the envelope is 0 before and ``final_height_m`` after."""
    lo = -radius_m - 2 * spacing_m
    hi = defect.extent_m + radius_m + 2 * spacing_m
    n = int(np.ceil((hi - lo) / spacing_m)) + 1
    x = lo + spacing_m * np.arange(n)
    return lo, spacing_m, wheel_envelope(x, defect, radius_m)


# --- AAR random irregularity -------------------------------------------------------------
# Vertical profile PSD of the AAR track classes (as given by Garg & Dukkipati, Dynamics of
# railway vehicle systems, 1984, after the FRA/AAR track-geometry data):
#   S_v(Ω) = k · A_v · Ω_c² / (Ω² (Ω² + Ω_c²))   [cm²/(rad/m)], Ω [rad/m], k = 0.25.
AAR_K = 0.25
AAR_OMEGA_C_RAD_M = 0.8245
AAR_AV_CM2_RAD_M = {1: 1.2107, 2: 1.0181, 3: 0.6816, 4: 0.5376, 5: 0.2095, 6: 0.0339}


def aar_psd_m2_per_rad_m(omega_rad_m, track_class: int) -> np.ndarray:
    """One-sided vertical-profile PSD [m²/(rad/m)] of AAR class 1–6 at wavenumbers Ω [rad/m]."""
    if track_class not in AAR_AV_CM2_RAD_M:
        raise ValueError(f"AAR track class must be 1..6, got {track_class!r}")
    om = np.asarray(omega_rad_m, dtype=float)
    wc = AAR_OMEGA_C_RAD_M
    return AAR_K * AAR_AV_CM2_RAD_M[track_class] * wc**2 / (om**2 * (om**2 + wc**2)) * 1e-4


def aar_irregularity(x_m, track_class: int, rng: np.random.Generator, *,
                     wavelength_min_m: float = 1.0, wavelength_max_m: float = 50.0, n_waves: int = 400) -> np.ndarray:
    """A sample of AAR class ``track_class`` vertical irregularity [m, upwards] at x_m [m]:
    a sum of n_waves cosines with amplitudes sqrt(2 S ΔΩ) and phases drawn from ``rng``
    (passed in: no hidden randomness), over the given wavelength band."""
    om = np.linspace(2 * np.pi / wavelength_max_m, 2 * np.pi / wavelength_min_m, n_waves)
    dom = om[1] - om[0]
    amp = np.sqrt(2 * aar_psd_m2_per_rad_m(om, track_class) * dom)
    phase = rng.uniform(0, 2 * np.pi, n_waves)
    x = np.asarray(x_m, dtype=float)
    return (amp[None, :] * np.cos(np.multiply.outer(x, om) + phase[None, :])).sum(axis=-1)


def load_defects(path) -> dict:
    """The defects file of a line (config/defects/*.yaml) → {id: (Defect, position_m)}, validated.
    Each entry: id, type, height_mm, length_mm (default 5), position_m (default 0) and rails
    (both | left | right, default both)."""
    import pathlib

    from railvib.config import ConfigError, Fields, load_yaml
    path = pathlib.Path(path)
    top = Fields(load_yaml(path), path)
    top.reject_unknown(("defects", "description"))
    out = {}
    for d in top.items("defects"):
        d.reject_unknown(("id", "type", "height_mm", "length_mm", "position_m", "rails"))
        did = d.string("id")
        if did in out:
            raise ConfigError(path, d.name("id"), "an id used once", did, has_got=True)
        kind = d.string("type", choices=[k for k in DEFECT_TYPES if k != "none"])
        rails = d.raw("rails", "both")
        if rails not in DEFECT_RAILS:
            raise ConfigError(path, d.name("rails"), "a rail of the track: both, left or right", rails, has_got=True)
        try:
            defect = Defect(kind, d.number("height_mm", positive=True) * 1e-3,
                            d.number("length_mm", 5.0, positive=True) * 1e-3, rails)
        except ValueError as exc:
            raise ConfigError(path, d.name("type"), str(exc)) from None
        out[did] = (defect, d.number("position_m", 0.0))
    return out
