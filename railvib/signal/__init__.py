"""Signal metrics over arrays: pure functions and streaming meters, SI units (m/s, s, Hz)."""
