"""The default mesh and time step are converged (docs/convergence.md): against a finer reference,
4 rail elements per sleeper bay at a quarter of the step, fine throughout, the default run (the
shipped track's elements_per_bay, default_time_step, the default coarse steps) gives the peak
contact force within 1 % and the PPV at a receiver within 0.5 %. A short run covering the first
impact(s) of the T2006 on the ballasted track."""
import dataclasses

import numpy as np
import pytest

from railvib.physics import Defect, simulate_passage
from railvib.physics.track import load_track
from railvib.prediction.mobility import Mobility
from railvib.prediction.predict import predict_velocity

KW = dict(lead_in_s=0.1, duration_s=0.3)


def receiver_mobility():
    """An SDOF band-pass transfer mobility (f0 = 22 Hz, ζ = 0.35, 1e-7 (m/s)/N at f0) with the
    delay of 7 m at 150 m/s, coherent over 0.5–200 Hz."""
    f = np.arange(0.5, 200.0 + 1e-9, 0.5)
    w, w0, z = 2 * np.pi * f, 2 * np.pi * 22.0, 0.35
    m = 1e-7 * (2j * z * w * w0) / (w0**2 - w**2 + 2j * z * w * w0) * np.exp(-1j * w * 7 / 150)
    return Mobility(f, m[None, :], np.ones((1, f.size)), ["r"], 1, 400.0)


def ppv(res):
    v = predict_velocity(receiver_mobility(), res.total_dynamic_force_n()[None, :], res.sample_rate_hz,
                         static_n=np.zeros(1), band_hz=(10.0, 90.0))
    return np.abs(v).max()


@pytest.mark.parametrize("defect, kmh", [(Defect("pulse", 1e-3, 5e-3), 80), (Defect("step_up", 1e-3), 50),
                                         (Defect("step_up", 1e-3), 20)],
                         ids=["pulse-80kmh", "step_up-50kmh", "step_up-20kmh"])
def test_default_mesh_and_step_are_within_1_percent_peak_and_half_a_percent_ppv(defect, kmh):
    v = kmh / 3.6
    default = simulate_passage("t2006", "ballasted", defect, v, **KW)
    finer = simulate_passage("t2006", dataclasses.replace(load_track("ballasted"), elements_per_bay=4), defect, v,
                             default.dt_s / 4, coarse_factor=1, **KW)
    assert default.peak_force_n.max() > 2.5 * default.static_wheel_load_n.max()  # an impact is in the run
    assert default.peak_force_n.max() == pytest.approx(finer.peak_force_n.max(), rel=0.01)
    assert ppv(default) == pytest.approx(ppv(finer), rel=0.005)


def test_one_element_per_bay_is_not_converged():
    """The yardstick has teeth: one element per bay overestimates the peak by several per cent."""
    d, v = Defect("step_up", 1e-3), 50 / 3.6
    coarse = simulate_passage("t2006", dataclasses.replace(load_track("ballasted"), elements_per_bay=1), d, v, **KW)
    fine = simulate_passage("t2006", dataclasses.replace(load_track("ballasted"), elements_per_bay=4), d, v,
                            coarse.dt_s / 2, **KW)
    assert coarse.peak_force_n.max() > 1.02 * fine.peak_force_n.max()
