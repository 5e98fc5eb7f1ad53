"""The experimental half of the hybrid method (seeds 001–003): transfer mobilities from drop-weight
tests, and the predicted velocity at a receiver, v(t) = IDFT(M(f) · DFT(F_dyn(t))).

- :mod:`mobility` — estimating M(f) = V(f)/F(f) (H1, averaged over hits) with its coherence;
- :mod:`predict` — the predicted velocity of a passage from the simulated wheel/rail forces.
"""
from railvib.prediction.mobility import Mobility, detect_hits, estimate_mobility, load_mobility  # noqa: F401
from railvib.prediction.predict import predict_velocity  # noqa: F401
