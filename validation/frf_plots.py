"""Frequency-response overlays for the report (the frequency-response study) and scripts.

:func:`frf_overlay_data` is matplotlib-free: the magnitude and phase of one output/input pair
of several :class:`~flexmodes.modal.FrequencyResponse` (exact, modal superpositions, a time
domain estimate) and their deviation from the first, as plain arrays for tables or any
plotting tool. :func:`frf_figure` draws them (magnitude on a log scale, phase below, poles
and antiresonances marked if given) on an Agg canvas and returns the Figure, like
:mod:`validation.plotting`.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from flexmodes.modal import FrequencyResponse


@dataclass(frozen=True)
class OverlayCurve:
    """One curve of an overlay.

    Attributes
    ----------
    label : str
    frequency_hz, magnitude, phase_deg : ndarray, shape (f,)
    deviation : ndarray, shape (f,)
        |H - H_ref| / |H_ref| against the first curve, interpolated to this curve's grid
        (NaN for the first curve itself).
    """

    label: str
    frequency_hz: np.ndarray
    magnitude: np.ndarray
    phase_deg: np.ndarray
    deviation: np.ndarray


def frf_overlay_data(
    responses: Sequence[FrequencyResponse],
    *,
    labels: Sequence[str],
    output,
    input,
) -> list[OverlayCurve]:
    """The curves of one output/input pair of ``responses`` (the first is the reference)."""
    if len(responses) != len(labels) or not responses:
        raise ValueError("give one label per response, and at least one response")
    ref = responses[0].pair(output, input)
    f_ref = responses[0].frequency_hz
    curves = []
    for k, (r, label) in enumerate(zip(responses, labels, strict=True)):
        h = r.pair(output, input)
        f = r.frequency_hz
        if k == 0:
            dev = np.full(f.size, math.nan)
        else:
            ref_here = np.interp(f, f_ref, ref.real) + 1j * np.interp(f, f_ref, ref.imag)
            with np.errstate(divide="ignore", invalid="ignore"):
                dev = np.abs(h - ref_here) / np.abs(ref_here)
        curves.append(
            OverlayCurve(
                label=label,
                frequency_hz=f,
                magnitude=np.abs(h),
                phase_deg=np.degrees(np.angle(h)),
                deviation=dev,
            )
        )
    return curves


def frf_figure(
    responses: Sequence[FrequencyResponse],
    *,
    labels: Sequence[str],
    output,
    input,
    poles_hz: Sequence[float] | np.ndarray = (),
    zeros_hz: Sequence[float] | np.ndarray = (),
    log_frequency: bool = False,
) -> Figure:
    """Magnitude and phase of one output/input pair of several responses, overlaid.

    Parameters
    ----------
    responses : sequence of FrequencyResponse
        The first is drawn solid, the others dashed and dotted.
    labels : sequence of str
        One per response.
    output, input : channels of :mod:`flexmodes.channels`
        The pair drawn.
    poles_hz, zeros_hz : sequence of float
        Natural frequencies (grey lines) and antiresonances (dotted), Hz.
    log_frequency : bool
        A logarithmic frequency axis (for grids spanning decades).
    """
    curves = frf_overlay_data(responses, labels=labels, output=output, input=input)
    fig = Figure(figsize=(7.5, 5.5), layout="constrained")
    FigureCanvasAgg(fig)
    ax_mag, ax_ph = fig.subplots(2, 1, sharex=True, height_ratios=(2, 1))
    styles = ("-", "--", ":", "-.")
    for k, c in enumerate(curves):
        ax_mag.semilogy(c.frequency_hz, c.magnitude, styles[k % 4], label=c.label, lw=1.2)
        ax_ph.plot(c.frequency_hz, c.phase_deg, styles[k % 4], lw=1.0)
    top = max(float(c.frequency_hz.max()) for c in curves)
    for p in (v for v in poles_hz if v <= top):
        ax_mag.axvline(p, color="0.6", lw=0.6)
    for z in (v for v in zeros_hz if v <= top):
        ax_mag.axvline(z, color="0.6", lw=0.6, ls=":")
    ax_mag.set_ylabel(f"|{output.label} / {input.label}| ({output.unit} / {input.unit})")
    ax_ph.set_ylabel("phase (deg)")
    ax_ph.set_xlabel("frequency (Hz)")
    if log_frequency:
        ax_ph.set_xscale("log")
    ax_mag.legend(fontsize=8)
    ax_mag.grid(True, which="both", lw=0.3)
    ax_ph.grid(True, lw=0.3)
    return fig
