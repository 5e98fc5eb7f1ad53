"""US FTA (Transit Noise and Vibration Impact Assessment Manual) velocity level.

VdB = 20 log10(v_rms / v_ref), v_ref = 1 micro-inch/s = 2.54e-8 m/s, v_rms over 1 s.
Criteria for ground-borne vibration (frequent / infrequent events) by land-use category.
"""
from types import MappingProxyType

import numpy as np

V_REF_M_S = 2.54e-8   #: 1 micro-inch per second [m/s]
RMS_WINDOW_S = 1.0    #: averaging time of v_rms [s]
#: Criteria [VdB]: category -> (frequent events, infrequent events).
CRITERIA_VDB = MappingProxyType({1: (65.0, 65.0), 2: (72.0, 80.0), 3: (75.0, 83.0)})


def vdb(v_rms_m_s):
    """Velocity level [VdB] of an r.m.s. velocity [m/s]; NaN for zero (no level)."""
    v = np.asarray(v_rms_m_s, dtype=float)
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.where(v > 0, 20.0 * np.log10(np.where(v > 0, v, 1.0) / V_REF_M_S), np.nan)
