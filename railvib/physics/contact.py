"""Non-linear Hertz wheel/rail contact, F = K_H · δ^{3/2} for δ > 0, and 0 (loss of contact,
no tension) otherwise (seed 000 eq. 3, seed 002 eq. 1)."""
from __future__ import annotations


def hertz_constant_zhai(radius_m: float) -> float:
    """Hertz constant K_H [N/m^1.5] of a wheel of radius radius_m [m] on a rail, from Zhai's
    contact flexibility G = 3.86 R^−0.115 × 10⁻⁸ m/N^(2/3): K_H = G^−3/2
    (≈ 1.1 × 10¹¹ N/m^1.5 for R = 0.34 m, physics.md)."""
    if not radius_m > 0:
        raise ValueError(f"wheel radius must be > 0 m, got {radius_m!r}")
    g = 3.86 * radius_m ** (-0.115) * 1e-8
    return float(g ** -1.5)


def linearised_stiffness(load_n: float, k_h: float) -> float:
    """Contact stiffness dF/dδ [N/m] about a static load [N]: (3/2) K_H^(2/3) P0^(1/3)."""
    return 1.5 * k_h ** (2 / 3) * load_n ** (1 / 3)
