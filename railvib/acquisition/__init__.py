"""Data acquisition, device side (no ROS): backends that read devices or files, per-channel
calibration to SI velocity, and the chunker that cuts calibrated samples into chunks with gap,
clipping and NaN flags. The ``sensor_driver`` node only turns chunks into messages.
"""
