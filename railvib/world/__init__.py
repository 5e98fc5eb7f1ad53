"""A simulated world for the sensor driver's ``sim`` backend and for testing the prediction.

Pure Python (no rclpy). A world file (config/worlds/*.yaml, :func:`load_world`) describes the line, its
true defect, the traffic, a ground/building transfer to the receivers that the predictor is not
given, the noise and the instrument chain; :class:`World` turns it into ADC codes block by block,
with the ground truth of every passage; :func:`run_drop_test` performs a virtual drop-weight test at
the defect and writes the CSV that ``railvib mobility`` reads.
"""
from railvib.world.config import WorldConfig, load_world, resolve_world_path
from railvib.world.droptest import DropTestResult, run_drop_test
from railvib.world.ground import Ground
from railvib.world.instrument import Adc, Geophone, geophone_response
from railvib.world.world import Block, PassageResponse, World

__all__ = ["WorldConfig", "load_world", "resolve_world_path", "World", "Block", "PassageResponse", "Ground",
           "Adc", "Geophone", "geophone_response", "DropTestResult", "run_drop_test"]
