"""Figures people would rather look at: time histories, KB_F(t), spectra, the DIN 4150-3 chart."""
from __future__ import annotations

import numpy as np

from railvib.signal.meter import kb_f_series
from railvib.standards import din4150_3


def _plt():
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    return plt


def din4150_3_chart(ax, points, location="foundation", duration="short_term", rings=False):
    """Guideline lines of the three building lines and the measured (frequency, PPV) points;
    ``rings``: each point smaller than the one before, so that one on another shows as a ring."""
    f = np.geomspace(1.0, 100.0, 200)
    for line, style in ((1, "-"), (2, "--"), (3, ":")):
        g = [din4150_3.guideline_mm_s(x, line, location, duration) for x in f]
        ax.plot(f, g, "k" + style, lw=1.2, label=f"line {line}: {din4150_3.LINE_NAMES[line]}")
    for k, (name, freq, ppv) in enumerate(points):
        if freq is not None and np.isfinite(freq):
            ax.plot(freq, ppv, "o", ms=max(3.0, 9.0 - 2.0 * k) if rings else 6, color=f"C{k % 10}", label=name)
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_xlim(1, 100)
    from matplotlib.ticker import FixedLocator, NullFormatter, ScalarFormatter
    ax.yaxis.set_major_locator(FixedLocator([1, 2, 3, 5, 8, 10, 15, 20, 30, 40, 50, 100]))
    ax.xaxis.set_major_locator(FixedLocator([1, 2, 5, 10, 20, 50, 100]))
    for axis in (ax.xaxis, ax.yaxis):
        axis.set_major_formatter(ScalarFormatter())
        axis.set_minor_formatter(NullFormatter())
    ax.set_xlabel("dominant frequency [Hz]")
    ax.set_ylabel("PPV [mm/s]")
    ax.set_title(f"DIN 4150-3, {location.replace('_', ' ')}, {duration.replace('_', '-')}")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=7)


def analyze_figure(path, record, report, settings):
    """Four panels: velocity, KB_F(t), amplitude spectrum, DIN 4150-3 chart; written to ``path``."""
    plt = _plt()
    fig, axes = plt.subplots(2, 2, figsize=(13, 8.5))
    t = record.t0_s + np.arange(record.v_m_s.shape[1]) / record.fs_hz
    kbf = kb_f_series(record.v_m_s, record.fs_hz)
    ch = report["channels"]
    # the largest PPV drawn first, so that the smaller channels lie on top and stay visible; every
    # panel in that order, so a channel has one colour throughout (the chart's points too)
    order = sorted(range(len(record.channels)), key=lambda i: -(ch.get(record.channels[i], {}).get("ppv_mm_s") or 0.0))
    n = record.v_m_s.shape[1]
    hann = np.hanning(n)
    fr = np.fft.rfftfreq(n, 1 / record.fs_hz)
    for k, i in enumerate(order):
        name = record.channels[i]
        lw = max(0.4, 1.1 - 0.25 * k)   # a channel equal to another one still shows beneath it
        axes[0, 0].plot(t, record.v_m_s[i] * 1e3, lw=lw, label=name)
        axes[0, 1].plot(t, kbf[i], lw=lw, label=name)
        # amplitude spectrum of the Hann-windowed record, scaled so that a steady sine reads its amplitude
        spec = np.abs(np.fft.rfft(record.v_m_s[i] * hann)) * 2 / (0.5 * n) * 1e3
        axes[1, 0].plot(fr[1:], spec[1:], lw=lw, label=name)
    axes[0, 0].set(xlabel="time [s]", ylabel="velocity [mm/s]", title="velocity")
    lim = next(iter(ch.values()))["din4150_2"] if ch else None
    if lim:
        axes[0, 1].axhline(lim["a_u"], color="g", ls="--", lw=1, label=f"A_u = {lim['a_u']:.3g}")
        if lim["a_o_is_criterion"]:
            axes[0, 1].axhline(lim["a_o"], color="r", ls="--", lw=1, label=f"A_o = {lim['a_o']:.3g}")
    axes[0, 1].set(xlabel="time [s]", ylabel="KB_F [-]", title=f"KB_F(t), DIN 4150-2 ({settings.din4150_2_class})")
    axes[1, 0].set(xlabel="frequency [Hz]", ylabel="amplitude [mm/s]", title="amplitude spectrum (Hann)",
                   xlim=(0, min(100, record.fs_hz / 2)))
    din4150_3_chart(axes[1, 1], [(n, ch[n]["dominant_frequency_hz"], ch[n]["ppv_mm_s"])
                                 for n in [record.channels[i] for i in order] + [n for n in ch if n not in record.channels]],
                    settings.location, settings.duration, rings=True)
    for ax in axes.flat[:3]:
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=7, loc="upper right")   # "best" searches every plotted point: seconds per panel
    fig.suptitle(f"railvib analyze — {record.source}")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def mobility_figure(path, mob):
    """|M(f)| and coherence of every receiver."""
    plt = _plt()
    fig, (a1, a2) = plt.subplots(2, 1, figsize=(9, 7), sharex=True)
    for i, n in enumerate(mob.receivers):
        a1.semilogy(mob.frequency_hz, np.abs(mob.values[i]) * 1e6, lw=0.9, label=n)
        a2.plot(mob.frequency_hz, mob.coherence[i], lw=0.9, label=n)
    a2.axhline(mob.coherence_min, color="k", ls=":", lw=1)
    a1.set(ylabel="|M| [µm/s/N]", title=f"transfer mobility ({mob.hits} hits)", xlim=(0, min(150, mob.fs_hz / 2)))
    a2.set(xlabel="frequency [Hz]", ylabel="coherence γ² [-]", ylim=(0, 1.05))
    for a in (a1, a2):
        a.grid(True, alpha=0.3)
        a.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def prediction_figure(path, t, v, names, report):
    plt = _plt()
    fig, axes = plt.subplots(1, 2, figsize=(13, 4.5))
    for i, n in enumerate(names):
        axes[0].plot(t, v[i] * 1e3, lw=0.7, label=n)
    axes[0].set(xlabel="time [s]", ylabel="predicted velocity [mm/s]", title="predicted velocity at the receivers")
    axes[0].grid(True, alpha=0.3)
    axes[0].legend(fontsize=8)
    din4150_3_chart(axes[1], [(n, r["dominant_frequency_hz"], r["ppv_mm_s"]) for n, r in report["receivers"].items()])
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
