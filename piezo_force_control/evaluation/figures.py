"""
PNG figures of runs, drawn with matplotlib's Agg canvas (no display, no pyplot state).

* :func:`plot_run`: one run, one PNG with four stacked axes sharing the time axis: force and
  setpoint, force error (steady window shaded), estimated and true disturbance, voltage.
* :func:`plot_comparison`: the runs of one scenario on shared axes, in the manner of the
  paper's Figures 5-12: force of every controller with the setpoint, force error, the error
  zoomed on the steady window, and the disturbance estimates against the true disturbance.

Forces are drawn in mN, voltages in V, time in s from the run's first sample.
"""

from __future__ import annotations

from collections.abc import Sequence
import os
from pathlib import Path

from matplotlib.axes import Axes
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
import numpy as np

from piezo_force_control.evaluation.metrics import judged_force, window_of
from piezo_force_control.evaluation.trace import Trace

MN = 1e3
"""N -> mN."""

COLORS = {'proposed': 'tab:blue', 'pi': 'tab:red', 'adrc': 'tab:purple', 'impedance': 'tab:green'}
"""Line colour and drawing order of each controller (others: matplotlib's cycle, last)."""


def _force(trace: Trace) -> np.ndarray:
    """Return the force the metrics judge: the true contact force if recorded, else measured."""
    return judged_force(trace)


def run_title(trace: Trace) -> str:
    """Return "scenario / controller" of a run (``?`` where unknown)."""
    return f'{trace.meta.get("scenario") or "?"} / {trace.meta.get("controller") or "?"}'


def _save(figure: Figure, path: str | os.PathLike) -> Path:
    out = Path(path)
    out.parent.mkdir(parents=True, exist_ok=True)
    FigureCanvasAgg(figure)
    figure.savefig(out, format='png', dpi=120)
    return out


def _shade(axes: Axes, window: tuple[float, float]) -> None:
    axes.axvspan(window[0], window[1], color='0.92', zorder=0)


def plot_run(trace: Trace, path: str | os.PathLike, title: str | None = None,
             window: tuple[float, float] | None = None) -> Path:
    """
    Draw one run: force, force error, disturbance and voltage over time, as one PNG.

    Parameters
    ----------
    trace : Trace
        The run.
    path : path-like
        PNG file to write (folders are created).
    title : str, optional
        Figure title (default: "scenario / controller" from ``trace.meta``).
    window : (float, float), optional
        Steady window (s) shaded on the error axis (default: the metrics' one).

    Returns
    -------
    Path
        The PNG written.

    """
    window = window or window_of(trace)
    figure = Figure(figsize=(9.0, 10.0), layout='constrained')
    axes = figure.subplots(4, 1, sharex=True)
    t = trace.time
    force_axes, error_axes, disturbance_axes, voltage_axes = axes
    force_axes.plot(t, trace.force * MN, lw=0.6, color='0.6', label='measured F')
    if np.any(np.isfinite(trace.contact_force)):
        force_axes.plot(t, trace.contact_force * MN, lw=1.0, color='tab:blue',
                        label='true contact F_e')
    force_axes.plot(t, trace.setpoint * MN, '--', lw=1.0, color='k', label='setpoint F_d')
    force_axes.set_ylabel('force (mN)')
    force_axes.legend(loc='lower right', fontsize='small')

    _shade(error_axes, window)
    error_axes.plot(t, (_force(trace) - trace.setpoint) * MN, lw=0.8, color='tab:red')
    error_axes.axhline(0.0, color='k', lw=0.5)
    error_axes.set_ylabel('error F_e - F_d (mN)')

    disturbance_axes.plot(t, trace.disturbance_estimate * MN, lw=0.8, color='tab:orange',
                          label='estimate d_hat')
    if np.any(np.isfinite(trace.disturbance)):
        disturbance_axes.plot(t, trace.disturbance * MN, '--', lw=0.8, color='k',
                              label='true d')
    disturbance_axes.set_ylabel('disturbance (mN)')
    disturbance_axes.legend(loc='lower right', fontsize='small')

    voltage_axes.plot(t, trace.voltage, lw=0.8, color='tab:purple')
    voltage_axes.set_ylabel('voltage command (V)')
    voltage_axes.set_xlabel('time (s)')
    for ax in axes:
        ax.grid(True, lw=0.3)
    figure.suptitle(title or f'Force control: {run_title(trace)}')
    return _save(figure, path)


def plot_comparison(traces: Sequence[Trace], path: str | os.PathLike,
                    scenario: str | None = None,
                    window: tuple[float, float] | None = None) -> Path:
    """
    Draw several runs of one scenario on shared axes (the paper's Figures 5-12).

    Four axes: force of every run with the setpoint; force error; the error zoomed on the
    steady ``window``; disturbance estimates with the true disturbance (dashed).

    Parameters
    ----------
    traces : sequence of Trace
        The runs, labelled by ``meta['controller']`` (else their source).
    path : path-like
        PNG file to write.
    scenario : str, optional
        Named in the title (default: the first run's ``meta['scenario']``).
    window : (float, float), optional
        Steady window (s) of the zoom (default: the metrics' one of the first run).

    Returns
    -------
    Path
        The PNG written.

    """
    if not traces:
        raise ValueError('plot_comparison needs at least one trace')
    order = {name: i for i, name in enumerate(COLORS)}
    traces = sorted(traces, key=lambda t: order.get(t.meta.get('controller', ''), len(order)))
    scenario = scenario or traces[0].meta.get('scenario') or '?'
    window = window or window_of(traces[0])
    figure = Figure(figsize=(9.0, 11.0), layout='constrained')
    force_axes, error_axes, zoom_axes, disturbance_axes = figure.subplots(4, 1)
    error_axes.sharex(force_axes)
    disturbance_axes.sharex(force_axes)
    _shade(error_axes, window)
    truth_drawn = False
    for number, trace in enumerate(traces):
        label = trace.meta.get('controller') or Path(str(trace.meta.get('source', number))).name
        color = COLORS.get(label, f'C{number % 10}')
        t, error = trace.time, (_force(trace) - trace.setpoint) * MN
        force_axes.plot(t, _force(trace) * MN, lw=0.9, color=color, label=label)
        error_axes.plot(t, error, lw=0.8, color=color, label=label)
        inside = (t >= window[0]) & (t < window[1])
        zoom_axes.plot(t[inside], error[inside], lw=0.8, color=color, label=label)
        disturbance_axes.plot(t, trace.disturbance_estimate * MN, lw=0.8, color=color,
                              label=f'{label}: d_hat')
        if not truth_drawn and np.any(np.isfinite(trace.disturbance)):
            disturbance_axes.plot(t, trace.disturbance * MN, '--', lw=0.9, color='k',
                                  label='true d')
            truth_drawn = True
    reference = traces[0]
    force_axes.plot(reference.time, reference.setpoint * MN, '--', lw=1.0, color='k',
                    label='setpoint F_d')
    force_axes.set_ylabel('force F_e (mN)')
    force_axes.set_title('force tracking')
    error_axes.axhline(0.0, color='k', lw=0.5)
    error_axes.set_ylabel('error F_e - F_d (mN)')
    error_axes.set_title('force error (steady window shaded)')
    zoom_axes.axhline(0.0, color='k', lw=0.5)
    zoom_axes.set_xlim(*window)
    zoom_axes.set_ylabel('error F_e - F_d (mN)')
    zoom_axes.set_title(f'force error, steady window {window[0]:g}-{window[1]:g} s')
    disturbance_axes.set_ylabel('disturbance (mN)')
    disturbance_axes.set_title('disturbance estimate vs true')
    disturbance_axes.set_xlabel('time (s)')
    zoom_axes.set_xlabel('time (s)')
    for ax in (force_axes, error_axes, zoom_axes, disturbance_axes):
        ax.grid(True, lw=0.3)
        ax.legend(loc='best', fontsize='small')
    figure.suptitle(f'Scenario {scenario}: ' + ' vs '.join(
        str(t.meta.get('controller') or '?') for t in traces))
    return _save(figure, path)
