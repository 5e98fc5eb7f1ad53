"""The shipped synthetic sites are what railvib.prediction.synthetic_site makes (deterministic),
and the seed-like mobility has the properties of seed 001 fig. 4 it imitates."""
import numpy as np
import pytest

from railvib.config import CONFIG_DIR
from railvib.prediction.mobility import load_mobility
from railvib.prediction.synthetic_site import SEED_LIKE_RECEIVERS, seed_like_mobility, seed_like_site_mobility

SHIPPED = {
    "seed001_like_mobility.npz": SEED_LIKE_RECEIVERS,
    "line4_j12_joint_mobility.npz": {"listed_front/z": 3.5, "listed_rear/z": 8.0},
    "line4_w7_weld_mobility.npz": {"house_front/z": 4.0, "house_rear/z": 9.0},
}


@pytest.mark.parametrize("name", sorted(SHIPPED))
def test_shipped_mobility_files_are_regenerated_exactly(name):
    shipped = load_mobility(CONFIG_DIR / "sites" / name)
    fresh = seed_like_site_mobility(SHIPPED[name])
    assert shipped.receivers == fresh.receivers
    # to round-off: numpy's complex exp and products round differently on different CPUs (SIMD
    # dispatch); measured 4e-16 relative between two x86-64 machines of this workplace
    np.testing.assert_allclose(shipped.values, fresh.values, rtol=1e-13, atol=0)
    np.testing.assert_array_equal(shipped.coherence, fresh.coherence)


def test_seed_like_mobility_peaks_at_22_hz_and_falls_13_db_from_track_to_foundation():
    """Seed 001 fig. 4: maximum at 21–23 Hz; 10–15 dB from the track edge to the foundation."""
    f = np.linspace(1, 200, 19901)
    m27, m69 = np.abs(seed_like_mobility(f, 2.7)), np.abs(seed_like_mobility(f, 6.9))
    assert 21.0 <= f[np.argmax(m27)] <= 23.0 and 21.0 <= f[np.argmax(m69)] <= 23.0
    drop = 20 * np.log10(m27.max() / m69.max())
    assert 10.0 <= drop <= 15.0
    # Rayleigh-wave delay: phase slope -2 pi r / c_R between the two receivers (c_R = 0.93 * 160 m/s)
    ph = np.unwrap(np.angle(seed_like_mobility(f, 6.9) / seed_like_mobility(f, 2.7)))
    slope = np.polyfit(2 * np.pi * f, ph, 1)[0]
    assert -slope == pytest.approx((6.9 - 2.7) / (0.93 * 160.0), rel=1e-6)
    mob = seed_like_site_mobility(SEED_LIKE_RECEIVERS)
    lo, hi = mob.valid_band_hz(0)
    assert lo <= 10.0 and hi >= 90.0 and mob.band_warnings() == []
