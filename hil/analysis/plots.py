"""PNG plots of a prediction: step responses, Bode of F_res/F_cmd, Bode of L1-L3."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from hil.analysis.metrics import evaluate
from hil.analysis.model import CONTINUOUS, LOOPS, SAMPLED, ModelParams, open_loop
from hil.analysis.response import freq_response, step_response


def _plt():  # type: ignore[no-untyped-def]
    import matplotlib

    matplotlib.use("Agg")  # files only; no display on CI machines
    import matplotlib.pyplot as plt
    return plt


def plot_step(p: ModelParams, duration_s: float, path: Path, title: str = "") -> Path:
    plt = _plt()
    fig, ax = plt.subplots(figsize=(8, 4.5))
    for kind, amp, style, label in ((SAMPLED, True, "-", "sampled-data (firmware, ZOH plant)"),
                                    (CONTINUOUS, False, "--", "continuous (paper)"),
                                    (CONTINUOUS, True, ":", "continuous + amplifier")):
        t, y = step_response(p, duration_s, kind=kind, amp=amp)
        ax.plot(t, y, style, label=label)
    ref = p.ideal_force_gain * p.force_cmd_n
    ax.axhline(ref, color="k", lw=0.6)
    for f in (0.98, 1.02):
        ax.axhline(ref * f, color="k", lw=0.4, ls=":")
    ax.set(xlabel="t [s]", ylabel="F_res [N]", title=title or "F_cmd step")
    ax.grid(True, alpha=0.3)
    ax.legend()
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path


def plot_bode_closed(p: ModelParams, path: Path, title: str = "") -> Path:
    plt = _plt()
    w = np.logspace(0, math.log10(math.pi / p.period_s) - 1e-6, 1500)
    fig, (a1, a2) = plt.subplots(2, 1, figsize=(8, 6), sharex=True)
    for kind, amp, style, label in ((SAMPLED, True, "-", "sampled-data"),
                                    (CONTINUOUS, False, "--", "continuous (paper)")):
        mag, ph = freq_response(p, w, kind=kind, amp=amp)
        a1.semilogx(w, 20 * np.log10(mag), style, label=label)
        a2.semilogx(w, ph, style, label=label)
    a1.set(ylabel="|F_res/F_cmd| [dB]", title=title or "F_res / F_cmd")
    a2.set(xlabel="w [rad/s]", ylabel="phase [deg]")
    for a in (a1, a2):
        a.grid(True, which="both", alpha=0.3)
    a1.legend()
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path


def plot_loops(p: ModelParams, path: Path, title: str = "") -> Path:
    plt = _plt()
    fig, (a1, a2) = plt.subplots(2, 1, figsize=(8, 6), sharex=True)
    for loop in LOOPS:
        for kind, amp, style in ((SAMPLED, True, "-"), (CONTINUOUS, False, "--")):
            sys = open_loop(p, kind, loop, amp)
            w = np.logspace(0, math.log10(math.pi / p.period_s) - 1e-6, 1500)
            h = evaluate(sys, w)
            lab = f"{loop} {'sampled' if kind == SAMPLED else 'continuous'}"
            a1.semilogx(w, 20 * np.log10(np.maximum(np.abs(h), 1e-300)), style, label=lab)
            a2.semilogx(w, np.degrees(np.unwrap(np.angle(h))), style, label=lab)
    a1.axhline(0, color="k", lw=0.6)
    a1.set(ylabel="|L| [dB]", title=title or "loop transfer functions L1 (14), L2 (17), L3 (19)")
    a2.set(xlabel="w [rad/s]", ylabel="phase [deg]")
    for a in (a1, a2):
        a.grid(True, which="both", alpha=0.3)
    a1.legend(fontsize=7, ncol=3)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path
