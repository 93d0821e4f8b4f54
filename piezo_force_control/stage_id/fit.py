"""
The fits of stage identification: hysteresis, free-space dynamics, stiffness, environment.

Model (paper eq. 30, at the sample times, voltage held over each period):
``m x'' + c x' + k x = k H(v) - F_e``. Divided by k, free space (``F_e = 0``) shows only
``H`` (m), the natural frequency ``w_n = sqrt(k / m)`` and the damping ratio
``zeta = c / (2 sqrt(k m))``: scaling m, c and k together leaves x(t) unchanged, so k needs a
force, which a contact recording gives (the blocked-force relation ``H(v) - x = F_e / k`` at
rest) or a data sheet.
"""

from __future__ import annotations

from dataclasses import dataclass
import math

import numpy as np
from piezo_force_control.hysteresis import FitReport, identify, PrandtlIshlinskii
from piezo_force_control.stage_id.recording import Recording

SETTLING_FACTOR = 5.834
"""``w t_s`` of a critically damped second-order step to within 2 %: ``(1 + u) e^-u = 0.02``."""


class IdentificationError(ValueError):
    """The data cannot identify what was asked (ill-conditioned, unexcited); nothing written."""


def quasi_static(rec: Recording, rate: float = 500.0, settle: float = 0.05) -> np.ndarray:
    """
    Return the samples where the stage follows the voltage quasi-statically.

    A sample is quasi-static when the voltage changes by at most ``rate`` (V/s) per period
    and none of the previous ``settle`` (s) changed faster (the ringing after a step).
    """
    dv = np.abs(np.diff(rec.voltage, prepend=rec.voltage[0])) / rec.period
    fast = dv > rate
    window = max(1, int(round(settle / rec.period)))
    last_fast = np.maximum.accumulate(np.where(fast, np.arange(fast.size), -window - 1))
    return np.arange(fast.size) - last_fast > window


@dataclass(frozen=True)
class HysteresisFit:
    """The chosen PI model, the RMS residue (m) of each operator count tried, and its report."""

    model: PrandtlIshlinskii
    report: FitReport
    tried: dict[int, float]


def fit_hysteresis(voltage: np.ndarray, position: np.ndarray, start: int = 4, stop: int = 24,
                   step: int = 2, gain: float = 0.10) -> HysteresisFit:
    """
    Fit the generalized PI model with a number of operators chosen by a stated criterion.

    Criterion: n = ``start``, ``start + step``, ...; the chosen n is the first one after which
    ``step`` more operators lower the RMS residue by less than ``gain`` (10 %), or ``stop``.
    Each fit is :func:`piezo_force_control.hysteresis.identify` (NNLS weights, envelope
    search) on the quasi-static samples given.
    """
    tried: dict[int, float] = {}
    fits = {}
    n = start
    model, report = identify(voltage, position, n_operators=n)
    tried[n], fits[n] = report.rms_error_m, (model, report)
    while n + step <= stop:
        model, report = identify(voltage, position, n_operators=n + step)
        tried[n + step], fits[n + step] = report.rms_error_m, (model, report)
        if report.rms_error_m > (1.0 - gain) * tried[n]:
            break
        n += step
    return HysteresisFit(*fits[n], tried)


@dataclass(frozen=True)
class DynamicsFit:
    """
    Free-space dynamics ``x = b + g G(s) H(v)``, ``G = w_n^2 / (s^2 + 2 zeta w_n s + w_n^2)``.

    Attributes
    ----------
    natural_frequency, damping_ratio, gain, offset : float
        w_n (rad/s), zeta, g, b (m) of the fit.
    std : tuple of float
        Their standard deviations from the LS covariance ``s^2 (J^T J)^-1`` (white residues
        assumed: a lower bound where the residue is coloured, e.g. hysteresis residue).
    rms_residue : float
        RMS of the position residue on the fitted samples (m).
    residue : ndarray
        Position residue on every sample (m).
    model_position : ndarray
        The fitted model's position on every sample (m).

    """

    natural_frequency: float
    damping_ratio: float
    gain: float
    offset: float
    std: tuple[float, float, float, float]
    rms_residue: float
    residue: np.ndarray
    model_position: np.ndarray


def simulate_dynamics(theta: np.ndarray, drive: np.ndarray, x0: float, period: float
                      ) -> np.ndarray:
    """
    Return x_k of ``x0 + b + g G(w)`` for ``theta = (w_n, zeta, g, b)``, zero-order hold.

    ``drive`` w_k = H(v_k) (m) is held over [t_k, t_k+1]; the stage is at rest at the start.
    """
    from scipy import signal
    wn, zeta, g, b = theta
    num, den, _ = signal.cont2discrete(([wn * wn], [1.0, 2.0 * zeta * wn, wn * wn]), period,
                                       'zoh')
    return x0 + b + g * signal.lfilter(np.ravel(num), den, drive - drive[0])


def fit_dynamics(rec: Recording, drive: np.ndarray, samples: np.ndarray,
                 guess: float | None = None) -> DynamicsFit:
    """
    Fit w_n, zeta (and a gain and offset) by output-error least squares on ``samples``.

    The model is the ZOH discretisation of eq. 30 divided by k, driven by the hysteresis
    model's ``drive = H(v)`` (m), simulated from rest over the whole recording
    (``scipy.optimize.least_squares``, trust-region, bounds ``0 < zeta < 5``,
    ``w_n < pi / period``). ``guess`` (rad/s) starts the search; by default the peak of the
    empirical frequency response.

    Raises
    ------
    IdentificationError
        Too few dynamic samples, or an ill-conditioned fit (relative standard deviation of
        w_n or zeta above 5 %, or a singular normal matrix).

    """
    from scipy import optimize
    if samples.sum() < 500:
        raise IdentificationError(f'{rec.name}: {int(samples.sum())} dynamic samples (steps, '
                                  'chirp), at least 500 needed; record with excite.chirp_'
                                  'duration and excite.step_duration > 0')
    period = rec.period
    x0 = float(rec.position[0])
    if guess is None:
        frequency, magnitude, _ = frequency_response(rec.voltage, rec.position, period, samples)
        guess = 2.0 * math.pi * float(frequency[np.argmax(magnitude)])
    scale = max(float(np.ptp(rec.position)), 1e-12)

    def residue(theta: np.ndarray) -> np.ndarray:
        return (simulate_dynamics(theta, drive, x0, period) - rec.position)[samples] / scale

    nyquist = math.pi / period
    start = np.array([min(guess, 0.9 * nyquist), 0.1, 1.0, 0.0])
    sol = optimize.least_squares(residue, start, bounds=([1e-3, 1e-6, 0.0, -scale],
                                                         [nyquist, 5.0, 10.0, scale]),
                                 x_scale=[start[0] * 0.1, 0.01, 0.01, 0.01 * scale])
    jac = np.asarray(sol.jac)  # dense: the default finite-difference Jacobian
    dof = max(1, sol.fun.size - jac.shape[1])
    s2 = float(np.dot(sol.fun, sol.fun)) / dof
    norms = np.linalg.norm(jac, axis=0)
    if not np.all(norms > 0.0):
        raise IdentificationError(f'{rec.name}: the dynamics are not excited (a parameter has '
                                  'no effect on the fit); record a chirp through the resonance')
    normal = (jac / norms).T @ (jac / norms)
    if np.linalg.cond(normal) > 1e12:
        raise IdentificationError(f'{rec.name}: ill-conditioned dynamics fit (condition '
                                  f'{np.linalg.cond(normal):.3g}); record a chirp through '
                                  'the resonance')
    cov = s2 * np.linalg.inv(normal) / np.outer(norms, norms)
    std = np.sqrt(np.diag(cov)) * np.array([1.0, 1.0, 1.0, scale])
    wn, zeta = float(sol.x[0]), float(sol.x[1])
    if std[0] > 0.05 * wn or std[1] > 0.05 * zeta:
        raise IdentificationError(
            f'{rec.name}: ill-conditioned dynamics fit: w_n = {wn:.4g} +- {std[0]:.3g} rad/s, '
            f'zeta = {zeta:.4g} +- {std[1]:.3g} (more than 5 %); record a longer chirp through '
            'the resonance (excite.chirp_*)')
    model = simulate_dynamics(sol.x, drive, x0, period)
    res = rec.position - model
    return DynamicsFit(wn, zeta, float(sol.x[2]), float(sol.x[3]),
                       (float(std[0]), float(std[1]), float(std[2]), float(std[3])),
                       float(np.sqrt(np.mean(res[samples] ** 2))), res, model)


def frequency_response(u: np.ndarray, y: np.ndarray, period: float, samples: np.ndarray,
                       segment: int = 2048) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """
    Return (frequency Hz, |Y/U|, phase rad) of the H1 estimate ``S_uy / S_uu`` on ``samples``.

    Welch averages over the longest run of consecutive ``samples``.
    """
    from scipy import signal
    idx = np.flatnonzero(samples)
    breaks = np.flatnonzero(np.diff(idx) > 1)
    runs = np.split(idx, breaks + 1)
    run = max(runs, key=len)
    uu, yy = u[run] - u[run].mean(), y[run] - y[run].mean()
    n = min(segment, len(run))
    f, suy = signal.csd(uu, yy, fs=1.0 / period, nperseg=n)
    _, suu = signal.welch(uu, fs=1.0 / period, nperseg=n)
    keep = (f > 0) & (suu > 1e-6 * suu.max())
    h = suy[keep] / suu[keep]
    return f[keep], np.abs(h), np.angle(h)


@dataclass(frozen=True)
class ContactFit:
    """
    What a contact recording gives.

    Attributes
    ----------
    stiffness, stiffness_std : float
        Stage stiffness k (N/m) from ``H(v) - x = F_e / k`` on quasi-static samples in contact
        (LS without intercept), and its standard deviation.
    environment_stiffness, environment_damping, contact_position : float
        k_e (N/m), c_e (N s/m), x_c (m) of ``F_e = k_e (x - x_c) + c_e x'`` (LS on every
        sample in contact).
    environment_std : tuple of float
        Standard deviations of k_e, c_e, x_c.
    rms_force_residue : float
        RMS residue of the environment fit (N).

    """

    stiffness: float
    stiffness_std: float
    environment_stiffness: float
    environment_damping: float
    contact_position: float
    environment_std: tuple[float, float, float]
    rms_force_residue: float


def _lstsq(a: np.ndarray, b: np.ndarray, what: str) -> tuple[np.ndarray, np.ndarray, float]:
    """Return (solution, standard deviations, RMS residue) of ``a p = b``; refuse singular."""
    norms = np.linalg.norm(a, axis=0)
    if not np.all(norms > 0.0) or np.linalg.cond(a / norms) > 1e8:
        raise IdentificationError(f'ill-conditioned {what} fit; record a contact run whose '
                                  'force and position vary (an excitation in contact)')
    sol, *_ = np.linalg.lstsq(a, b, rcond=None)
    res = b - a @ sol
    dof = max(1, b.size - a.shape[1])
    cov = float(res @ res) / dof * np.linalg.inv(a.T @ a)
    return sol, np.sqrt(np.diag(cov)), float(np.sqrt(np.mean(res ** 2)))


def fit_contact(rec: Recording, drive: np.ndarray, threshold: float,
                quasi: np.ndarray) -> ContactFit:
    """
    Fit the stage stiffness and the environment from a recording in contact.

    ``drive`` is H(v) (m) of the identified hysteresis along the recording; ``threshold`` (N)
    the force above which a sample is in contact; ``quasi`` the quasi-static samples.
    """
    contact = rec.in_contact(threshold)
    if contact.sum() < 200:
        raise IdentificationError(f'{rec.name}: {int(contact.sum())} samples in contact (force '
                                  f'> {threshold:g} N), at least 200 needed; record in contact')
    static = contact & quasi
    if static.sum() < 100:
        raise IdentificationError(f'{rec.name}: {int(static.sum())} quasi-static samples in '
                                  'contact, at least 100 needed (a slow excitation in contact)')
    sol, std, _ = _lstsq(rec.force[static, None], (drive - rec.position)[static],
                         'stage stiffness (H(v) - x = F_e / k)')
    if not sol[0] > 0.0:
        raise IdentificationError(f'{rec.name}: H(v) - x does not grow with the force '
                                  f'(1 / k = {sol[0]:.3g} m/N); is the hysteresis model of '
                                  'this stage?')
    k = 1.0 / float(sol[0])
    a = np.c_[rec.position[contact], rec.velocity[contact], np.ones(int(contact.sum()))]
    env, env_std, rms = _lstsq(a, rec.force[contact], "environment (F_e = k_e (x - x_c) + c_e x')")
    ke, ce = float(env[0]), float(env[1])
    xc = -float(env[2]) / ke
    xc_std = float(env_std[2]) / abs(ke)
    return ContactFit(k, float(std[0]) * k * k, ke, ce, xc,
                      (float(env_std[0]), float(env_std[1]), xc_std), rms)


def suggest_impedance(environment_stiffness: float, environment_damping: float,
                      settling_time: float) -> tuple[float, float]:
    """
    Return (M_c kg, C_c N s/m) that settle the force in ``settling_time`` (s), no overshoot.

    With S = 0 the loop is eq. 20, ``M_c x'' + C_c x' = F_d - F_e``; in an environment
    ``F_e = k_e (x - x_c) + c_e x'`` this is ``M_c x'' + (C_c + c_e) x' + k_e x = F_d + k_e x_c``:
    second order with ``w^2 = k_e / M_c`` and ``2 zeta w = (C_c + c_e) / M_c``. Critical
    damping (``zeta = 1``) settles to 2 % at ``w t_s = 5.834`` (:data:`SETTLING_FACTOR`), so
    ``M_c = k_e (t_s / 5.834)^2`` and ``C_c = 2 sqrt(k_e M_c) - c_e``.
    """
    if not (environment_stiffness > 0.0 and settling_time > 0.0):
        raise IdentificationError(f'k_e = {environment_stiffness!r} N/m and settling time '
                                  f'{settling_time!r} s must be > 0')
    omega = SETTLING_FACTOR / settling_time
    mass = environment_stiffness / omega ** 2
    damping = 2.0 * math.sqrt(environment_stiffness * mass) - environment_damping
    if not damping > 0.0:
        raise IdentificationError(f'the environment damping c_e = {environment_damping:.3g} '
                                  'N s/m alone over-damps this settling time; choose a '
                                  'shorter one')
    return mass, damping
