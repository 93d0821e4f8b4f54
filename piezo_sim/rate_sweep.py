"""
How fast must the loop run for the method to pay? RMS error under the 20 Hz disturbance.

For each control rate the proposed controller runs with its gains scaled to the rate
(:func:`piezo_sim.runner.rate_overrides`) and the PI baseline with gains re-tuned at that rate
by the same procedure as ``tune_pi`` (:func:`piezo_sim.tuning.tune`), and the ADRC baseline
re-tuned likewise by ``tune_adrc``'s procedure (:func:`piezo_sim.tuning_adrc.tune`), so none is
handicapped by gains chosen for another rate. Offline runner, 2 s runs, the steady window of
the table.
"""

from __future__ import annotations

from collections.abc import Sequence
import math
from typing import Any

from piezo_force_control import params
from piezo_force_control.evaluation.metrics import compute_metrics
from piezo_sim.runner import merge_overrides, rate_overrides, run_scenario
from piezo_sim.tuning import antiwindup_gain, tune
from piezo_sim.tuning_adrc import gains_overrides, tune as tune_adrc

RATES = (1000.0, 2000.0, 5000.0, 10000.0, 20000.0)
"""Control rates (Hz) of the sweep."""


def sweep(rates: Sequence[float] = RATES, duration: float = 2.0,
          scenario: str = 'disturbance_20hz', progress: bool = False) -> list[dict[str, Any]]:
    """Return ``[{rate_Hz, controller, rms_force_error_N, ...}]`` for proposed, PI, ADRC."""
    records = []
    for rate in rates:
        best = tune(rate=rate)
        pi = {params.NODE_CONTROLLER: {
            'pi.proportional_gain': best.proportional_gain,
            'pi.integral_gain': best.integral_gain,
            'pi.antiwindup_gain': antiwindup_gain(best.proportional_gain, best.integral_gain,
                                                  rate)}}
        adrc = tune_adrc(rate=rate)
        adrc_gains = (adrc.controller_bandwidth, adrc.observer_bandwidth, adrc.input_gain)
        for mode in ('proposed', 'pi', 'adrc'):
            overrides = merge_overrides(rate_overrides(rate), pi, gains_overrides(*adrc_gains))
            trace = run_scenario(scenario, mode, duration, overrides=overrides)
            metrics = compute_metrics(trace)
            records.append(dict(rate_Hz=rate, controller=mode,
                                rms_force_error_N=metrics.rms_force_error_N,
                                max_force_error_N=metrics.max_force_error_N,
                                pi_gains=(best.proportional_gain, best.integral_gain),
                                adrc_gains=adrc_gains))
            if progress:
                print(f'  rate sweep: {rate:7.0f} Hz {mode:8s} RMS '
                      f'{metrics.rms_force_error_N * 1e3:.4g} mN')
    return records


def plot(records: Sequence[dict[str, Any]], path: str, setpoint: float = 0.05) -> None:
    """Write the sweep as a log-log PNG figure: RMS force error (mN) against rate (kHz)."""
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    fig, ax = plt.subplots(figsize=(6.4, 4.2))
    labels = {'proposed': 'proposed (robust + observer)', 'pi': 'PI (re-tuned)',
              'adrc': 'ADRC (re-tuned)'}
    for mode, style in (('proposed', 'o-'), ('pi', 's--'), ('adrc', '^-.')):
        rows = [r for r in records if r['controller'] == mode]
        if rows:
            ax.loglog([r['rate_Hz'] / 1e3 for r in rows],
                      [r['rms_force_error_N'] * 1e3 for r in rows], style, label=labels[mode])
    ax.axhline(setpoint * 1e-3 * 1e3, color='grey', lw=0.8, ls=':')
    ax.text(1.0, setpoint * 1e-3 * 1e3 * 1.15, '0.1 % of F_d', color='grey', fontsize=8)
    ax.set_xlabel('control rate (kHz)')
    ax.set_ylabel('RMS force error, 20 Hz disturbance (mN)')
    ax.set_title('Control-rate sweep (offline runner, t in [1, 2) s)')
    ax.grid(True, which='both', lw=0.3)
    ax.legend()
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def markdown(records: Sequence[dict[str, Any]]) -> str:
    """Return the sweep as a Markdown table."""
    rates = sorted({r['rate_Hz'] for r in records})
    by = {(r['rate_Hz'], r['controller']): r for r in records}
    lines = ['| rate (kHz) | proposed RMS (mN) | PI RMS (mN) | PI / proposed | PI Kp, Ki (1/s) '
             '| ADRC RMS (mN) | ADRC / proposed | ADRC omega_c, omega_o (rad/s), b0 (1/s^2) |',
             '| --- | --- | --- | --- | --- | --- | --- | --- |']
    for rate in rates:
        p, q, a = by[rate, 'proposed'], by[rate, 'pi'], by.get((rate, 'adrc'))
        base = p['rms_force_error_N']
        ratio = q['rms_force_error_N'] / base if base else math.inf
        kp, ki = q['pi_gains']
        line = (f'| {rate / 1e3:g} | {base * 1e3:.4g} | {q["rms_force_error_N"] * 1e3:.4g} | '
                f'{ratio:.1f} | {kp:.3g}, {ki:.3g} |')
        if a is not None:
            wc, wo, b0 = a['adrc_gains']
            line += (f' {a["rms_force_error_N"] * 1e3:.4g} | '
                     f'{a["rms_force_error_N"] / base if base else math.inf:.1f} | '
                     f'{wc:.4g}, {wo:.4g}, {b0:.3g} |')
        else:
            line += ' - | - | - |'
        lines.append(line)
    return '\n'.join(lines)
