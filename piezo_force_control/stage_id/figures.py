"""PNG figures of a stage identification: hysteresis loops, Bode data vs model, residues."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
from piezo_force_control.stage_id.fit import frequency_response
from piezo_force_control.stage_id.stage import StageIdentification


def write_figures(result: StageIdentification, folder: str | os.PathLike) -> list[Path]:
    """Write ``hysteresis.png``, ``bode.png`` and ``residues.png`` into ``folder``."""
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    from scipy import signal

    out = Path(folder)
    out.mkdir(parents=True, exist_ok=True)
    rec, quasi = result.free, result.quasi
    model = result.hysteresis.model(rec.voltage)
    paths = []

    fig, ax = plt.subplots(figsize=(6, 4.5))
    ax.plot(rec.voltage[quasi], rec.position[quasi] * 1e6, '.', ms=1, label='recorded')
    ax.plot(rec.voltage[quasi], model[quasi] * 1e6, '-', lw=0.6,
            label=f'PI model, {result.hysteresis.model.n_operators} operators')
    ax.set(xlabel='voltage (V)', ylabel='displacement (um)', title='hysteresis loops')
    ax.legend()
    paths.append(out / 'hysteresis.png')
    fig.savefig(paths[-1], dpi=120, bbox_inches='tight')
    plt.close(fig)

    dyn = result.dynamics
    f, mag, phase = frequency_response(model, rec.position, rec.period, ~quasi)
    wn, zeta = dyn.natural_frequency, dyn.damping_ratio
    # The fitted model itself: the ZOH discretisation from w_k to x_k (fit.simulate_dynamics).
    num, den, _ = signal.cont2discrete((wn * wn, [1.0, 2.0 * zeta * wn, wn * wn]),
                                       rec.period, 'zoh')
    _, g = signal.freqz(np.ravel(num), den, worN=f, fs=1.0 / rec.period)
    g = dyn.gain * g
    fig, (a1, a2) = plt.subplots(2, 1, sharex=True, figsize=(6, 5))
    a1.loglog(f, mag, '.', ms=2, label='data (H1, Welch)')
    a1.loglog(f, np.abs(g), label='model')
    a1.set(ylabel='|x / H(v)|', title='free-space dynamics')
    a1.legend()
    a2.semilogx(f, np.degrees(np.unwrap(phase)), '.', ms=2)
    a2.semilogx(f, np.degrees(np.unwrap(np.angle(g))))
    a2.set(xlabel='frequency (Hz)', ylabel='phase (deg)')
    paths.append(out / 'bode.png')
    fig.savefig(paths[-1], dpi=120, bbox_inches='tight')
    plt.close(fig)

    fig, (a1, a2) = plt.subplots(2, 1, sharex=True, figsize=(6, 5))
    a1.plot(rec.time, np.where(quasi, rec.position - model, np.nan) * 1e9, lw=0.5)
    a1.set(ylabel='x - H(v) (nm)',
           title='residues: hysteresis (quasi-static samples), dynamics (below)')
    a2.plot(rec.time, dyn.residue * 1e9, lw=0.5)
    a2.set(xlabel='time (s)', ylabel='x - model (nm)')
    paths.append(out / 'residues.png')
    fig.savefig(paths[-1], dpi=120, bbox_inches='tight')
    plt.close(fig)
    return paths
