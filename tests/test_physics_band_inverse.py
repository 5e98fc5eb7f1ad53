"""The kernel's dense inverse of the effective track matrix (solver.band_inverse) against
numpy's dense inverse, and its reach against the entries it drops."""
import dataclasses

import numpy as np
import pytest

from railvib.physics import solver
from railvib.physics.passage import lower_band
from railvib.physics.track import build, load_track


@pytest.mark.parametrize("n_e", [1, 2, 4])
@pytest.mark.parametrize("dt", [4e-5, 6.4e-4, 2.56e-3])
def test_band_inverse_equals_the_dense_inverse_and_drops_only_negligible_entries(n_e, dt):
    trk = dataclasses.replace(load_track("ballasted"), elements_per_bay=n_e)
    tm = build(trk, 25)
    A = (tm.K + (2 / dt) * tm.C + (4 / dt**2) * tm.M).toarray()
    inv, reach = solver.band_inverse(*solver.band_factor_rows(lower_band(tm.K + (2 / dt) * tm.C + (4 / dt**2) * tm.M)))
    ref = np.linalg.inv(A)
    scale = np.abs(ref).max()
    np.testing.assert_allclose(inv, ref, rtol=0, atol=1e-12 * scale)
    np.testing.assert_allclose(inv @ A, np.eye(A.shape[0]), rtol=0, atol=1e-9)
    i, j = np.indices(ref.shape)
    assert np.abs(ref[np.abs(i - j) > reach]).max(initial=0.0) <= 1.01e-18 * scale  # beyond the reach: negligible
    assert np.abs(ref[np.abs(i - j) == reach]).max() > 0.99e-18 * scale              # and the reach is the last above it
