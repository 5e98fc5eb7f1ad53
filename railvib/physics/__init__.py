"""Vehicle / track / defect simulation: predicted wheel/rail forces of a passing vehicle.

The numerical half of the hybrid method of seeds 001–003: a multibody vehicle in the
vertical plane (vehicle.py) on Euler–Bernoulli rail finite elements on discrete supports
with a coupled lumped-mass foundation (track.py), coupled by non-linear Hertz contact
(contact.py) through a local defect seen by the wheel (defects.py), integrated with the
Newmark average-acceleration scheme (solver.py). Entry point: :func:`simulate_passage`.

    >>> from railvib.physics import Defect, simulate_passage
    >>> r = simulate_passage("t2006", "ballasted", Defect("pulse", 1e-3, 5e-3), 30 / 3.6)
    >>> r.force_n.shape          # (wheelsets, samples), N, compression positive

No ROS imports here; the simulator node converts PassageResult to messages.
"""
from railvib.physics.defects import DEFECT_TYPES, Defect
from railvib.physics.passage import PassageResult, default_time_step, simulate_passage
from railvib.physics.solver import ConvergenceError
from railvib.physics.track import Track, available_tracks, load_track
from railvib.physics.vehicle import Vehicle, available_vehicles, load_vehicle

__all__ = ["DEFECT_TYPES", "Defect", "PassageResult", "default_time_step", "simulate_passage", "ConvergenceError",
           "Track", "available_tracks", "load_track", "Vehicle", "available_vehicles", "load_vehicle"]
