"""Synthetic velocity records for tests (closed-form signals, seeded noise)."""
import numpy as np


def burst(fs_hz, duration_s, peak_m_s, f_hz=8.0, at_s=5.0, width_s=0.8, noise_m_s=2e-6, seed=1):
    """A Gaussian-windowed sine burst (a passage at a defect) on a little noise [m/s]."""
    t = np.arange(int(round(duration_s * fs_hz))) / fs_hz
    v = peak_m_s * np.exp(-((t - at_s) / width_s) ** 2) * np.sin(2 * np.pi * f_hz * (t - at_s) + np.pi / 2)
    v += noise_m_s * np.random.default_rng(seed).standard_normal(t.size)
    return t, v


def write_csv(path, t, columns: dict, unit_scale=1.0):
    names = list(columns)
    data = np.column_stack([t] + [np.asarray(columns[n]) * unit_scale for n in names])
    np.savetxt(path, data, delimiter=",", header=",".join(["time"] + names), comments="", fmt="%.9g")
    return path


def sensors_yaml(path, record, sensor_id="geo1", pace="realtime", loop=False, unit="m/s", chunk_s=0.05,
                 columns=("z",)):
    axes = "\n".join(f"      - {{axis: {c}, channel: {c}, calibration: {{input: velocity, unit: {unit}}}}}"
                     for c in columns)
    path.write_text(f"""device: test_daq
chunk_s: {chunk_s}
backend: {{type: file, path: {record}, pace: {pace}, loop: {str(loop).lower()}}}
sensors:
  - id: {sensor_id}
    kind: geophone
    location: foundation
    axes:
{axes}
""")
    return path
