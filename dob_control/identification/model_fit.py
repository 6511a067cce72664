"""
Fit of ``Td R(s)`` and of the reduced model to measured frequency responses.

``Td R(s)`` is the delay, PI and two-mass model of docs/reference.md §1; the responses are those of
the identification, docs/reference.md §3.

What is measured is a *sampled-data* response: the command velocity is held constant over
each period (zero-order hold, reference §1.1), goes through the delay and the continuous inner loop
``R``, and the output is sampled. Comparing that with the continuous ``Td(jw) R(jw)`` would
mistake the hold's half-sample lag for delay and bias the resonance. So the fit compares
like with like: `discrete_response` is the *exact* response of the sampled system, with the
total input delay ``delay_s + latency_samples / rate_hz`` (any fraction of a period; the
modified z-transform of the hold):

    x[k+1] = Phi x[k] + Gamma0 u[k-m] + Gamma1 u[k-m-1],   tau = m T + tau', 0 <= tau' < T
    Gamma0 = int_0^{T-tau'} e^{A s} ds B,   Gamma1 = e^{A (T-tau')} int_0^{tau'} e^{A s} ds B

``output='velocity'`` samples the velocity ``y[k] = v(t_k)``; ``output='pose'`` is the
finite difference of the sampled position, ``(x(t_k) - x(t_k-1))/T`` (the mean velocity over
the period), which is what `fr_estimation` computes from the measured pose by default.

R fixes the PI gains and the two-mass figures only up to one common scale, so ``kp`` and
``ki`` are given (the paper's ``Rcn = Rc``) and ``delay_s, M1, B1, M2, B2, k`` are fitted by
`scipy.optimize.least_squares` on the complex error weighted by the measured noise (with a
relative floor, so a noise-free response is fitted in relative error). The start is found
from the data: a reduced (single-mass) fit gives ``M1 + M2``, ``B1 + B2`` and the delay, then
a few starts spread over the plausible anti-resonance frequencies (the link mass and the
spring) are refined and the best kept.

The reduced model ``Rdn = 1/(Mrn s + Brn)`` (with ``Rcn = Rc``) is fitted the same way over
the band where a single mass can describe the robot (below ``band_hz``, default 5 Hz,
about a third of the anti-resonance; the fitted figures grow with the band as the
resonance starts to weigh in, which the report shows); ``tau_n = Brn / kin``.
"""
from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np
from scipy import optimize, signal

from dob_control.control import paper
from dob_control.control.plant import NOMINAL_DELAY_S, PIController, TwoMass, inner_loop_tf
from dob_control.control.zero_order_hold import delayed_hold_map


# ---------------------------------------------------------------------------------------------
# exact sampled-data response
# ---------------------------------------------------------------------------------------------

def discrete_response(tf, f_hz, rate_hz: float, delay_s: float = NOMINAL_DELAY_S,
                      latency_samples: int = 0, output: str = 'velocity') -> np.ndarray:
    """
    Exact response at ``f_hz`` of: hold at ``rate_hz`` -> delay -> ``tf`` -> sampler.

    ``tf`` is a strictly proper ``(num, den)`` (e.g. ``R(s)``); ``output`` is ``'velocity'``
    (sample the output) or ``'pose'`` (finite difference of the sampled integral of the
    output). The delay is ``delay_s + latency_samples / rate_hz`` in all.

    Computed mode by mode from the partial fractions of ``tf`` (``sum r_i / (s - p_i)``):
    each mode's hold integrals are scalars, ``(exp(p h) - 1) / p``, so an evaluation costs
    microseconds (this is the fit's inner loop). Falls back to the state-space form with
    matrix exponentials when poles are (nearly) repeated.
    """
    if output not in ('velocity', 'pose'):
        raise ValueError(f"output must be 'velocity' or 'pose', got {output!r}")
    T = 1.0 / rate_hz
    tau = float(delay_s) + latency_samples * T
    if tau < 0:
        raise ValueError(f'total delay must be >= 0, got {tau}')
    num = np.trim_zeros(np.atleast_1d(np.asarray(tf[0], float)), 'f')
    den = np.trim_zeros(np.atleast_1d(np.asarray(tf[1], float)), 'f')
    if num.size >= den.size:
        raise ValueError('discrete_response needs a strictly proper transfer function')
    if output == 'pose':
        den = np.append(den, 0.0)              # integrate: position
    m = int(np.floor(tau / T + 1e-12))
    frac = tau - m * T
    if frac < 1e-15:
        frac = 0.0
    z = np.atleast_1d(np.exp(2j * np.pi * np.asarray(f_hz, float) * T))
    poles = np.roots(den)
    mag = np.maximum(np.abs(poles[:, None]), np.abs(poles[None, :]))
    rel = np.abs(poles[:, None] - poles[None, :]) / np.maximum(mag, 1e-12)
    if poles.size > 1 and np.min(rel + np.eye(poles.size) * 1e300) < 1e-7:
        resp = _discrete_response_ss((num, den), z, T, m, frac)
    else:
        # residues r_i = num(p_i) / den'(p_i)
        r = np.polyval(num, poles) / np.polyval(np.polyder(den), poles)

        def hold(p, h):                       # int_0^h exp(p s) ds
            small = np.abs(p * h) < 1e-8
            safe = np.where(small, 1.0, p)
            return np.where(small, h * (1 + p * h / 2), np.expm1(p * h) / safe)

        h0 = T - frac
        g0 = hold(poles, h0)
        g1 = np.exp(poles * h0) * hold(poles, frac) if frac > 0 else np.zeros_like(poles)
        lam = np.exp(poles * T)
        zz = z[:, None]
        resp = ((r * (g0 + g1 / zz)) / (zz - lam)).sum(axis=1) * z ** (-m)
    if output == 'pose':
        resp = resp * (1 - 1 / z) / T
    return resp.reshape(np.shape(f_hz))


def _discrete_response_ss(tf, z, T, m, frac):
    """State-space version of the sampled response (repeated poles)."""
    A, B, C, _ = signal.tf2ss(*tf)
    Phi_full, G0, G1 = delayed_hold_map(A, B, T, frac)
    n = Phi_full.shape[0]
    M = z[:, None, None] * np.eye(n) - Phi_full
    G = G0[None, :, :] + G1[None, :, :] / z[:, None, None]
    return (C @ np.linalg.solve(M, G))[:, 0, 0] * z ** (-m)


# ---------------------------------------------------------------------------------------------
# the fit
# ---------------------------------------------------------------------------------------------

@dataclass
class TwoMassFit:
    """Fitted ``Td R`` of one response; ``kp``, ``ki`` as given."""

    kp: float
    ki: float
    delay_s: float
    M1: float
    B1: float
    M2: float
    B2: float
    k: float
    cost: float = float('nan')
    rms_rel_error: float = float('nan')
    std_errors: dict | None = None
    """Standard error of each fitted figure (same keys and units; see `standard_errors`)."""

    @property
    def dynamics(self) -> TwoMass:
        return TwoMass(self.M1, self.B1, self.M2, self.B2, self.k)

    @property
    def pi(self) -> PIController:
        return PIController(self.kp, self.ki)

    def as_dict(self) -> dict:
        return asdict(self)


@dataclass
class ReducedFit:
    """Fitted reduced model ``Rdn = 1/(Mrn s + Brn)`` with ``Rcn = (kp, ki)``."""

    kp: float
    ki: float
    Mrn: float
    Brn: float
    delay_s: float
    band_hz: float
    rms_rel_error: float = float('nan')

    @property
    def tau_n(self) -> float:
        return self.Brn / self.ki

    def as_dict(self) -> dict:
        d = asdict(self)
        d['tau_n'] = self.tau_n
        return d


@dataclass(frozen=True)
class SamplingModel:
    """
    How the measured response was sampled.

    Rate, whole samples of latency on top of the plant's delay, and which output (see
    `discrete_response`).
    """

    rate_hz: float = paper.RATE_HZ
    latency_samples: int = 0
    output: str = 'pose'

    def response(self, tf, f_hz, delay_s):
        return discrete_response(tf, f_hz, self.rate_hz, delay_s, self.latency_samples,
                                 self.output)


def _weights(H, std, rel_floor):
    s = np.where(np.isfinite(std), std, 0.0)
    return 1.0 / np.sqrt(s ** 2 + (rel_floor * np.abs(H)) ** 2)


def _residual(model, H, w):
    r = (model - H) * w
    return np.concatenate([r.real, r.imag])


def _two_mass_tf(pi, M1, B1, M2, B2, k):
    """
    ``R = Rc Rd / (1 + Rc Rd)`` multiplied out directly (the fit's inner loop).

    Equal to ``plant.inner_loop_tf`` up to the scaling of numerator and denominator.
    """
    num = np.convolve([pi.kp, pi.ki], [M2, B2, k])
    den = np.array([M1 * M2, M1 * B2 + M2 * B1, B1 * B2 + k * (M1 + M2), k * (B1 + B2), 0.0])
    den[1:] += num
    return num, den


def _two_mass_model(theta, pi, f, sampling):
    M1, B1, M2, B2, k = np.exp(theta[:5])
    return sampling.response(_two_mass_tf(pi, M1, B1, M2, B2, k), f, theta[5])


def _single_mass_model(theta, pi, f, sampling, delay=None):
    M, B = np.exp(theta[:2])
    d = theta[2] if delay is None else delay
    tf = (np.array([pi.kp, pi.ki]), np.array([M, pi.kp + B, pi.ki]))
    return sampling.response(tf, f, d)


def fit_reduced(f_hz, H, std=None, kp=paper.INNER_KP_NS_M, ki=paper.INNER_KI_N_M,
                sampling=SamplingModel(), band_hz: float = 5.0, delay_s: float | None = None,
                start=(paper.REDUCED_MRN_KG, paper.REDUCED_BRN_NS_M)) -> ReducedFit:
    """Fit ``Mrn, Brn`` (and the delay, unless given) on ``f <= band_hz``."""
    f = np.asarray(f_hz, float)
    sel = f <= band_hz
    if sel.sum() < 3:
        raise ValueError(f'fewer than 3 measured lines below {band_hz} Hz')
    f, Hs = f[sel], np.asarray(H)[sel]
    w = _weights(Hs, (np.full(Hs.shape, np.nan) if std is None else np.asarray(std)[sel]),
                 1e-3)
    pi = PIController(kp, ki)
    d0 = NOMINAL_DELAY_S if delay_s is None else delay_s
    best = None
    for M0 in (start[0], start[0] * 3, start[0] / 3):
        x0 = [np.log(M0), np.log(start[1])] + ([d0] if delay_s is None else [])
        lo = [-10, -10] + ([0.0] if delay_s is None else [])
        hi = [15, 15] + ([0.05] if delay_s is None else [])
        res = optimize.least_squares(
            lambda th: _residual(_single_mass_model(th, pi, f, sampling, delay_s), Hs, w),
            x0, bounds=(lo, hi), x_scale='jac')
        if best is None or res.cost < best.cost:
            best = res
    th = best.x
    model = _single_mass_model(th, pi, f, sampling, delay_s)
    rel = float(np.sqrt(np.mean(np.abs(model / Hs - 1) ** 2)))
    return ReducedFit(kp, ki, float(np.exp(th[0])), float(np.exp(th[1])),
                      float(th[2] if delay_s is None else delay_s), band_hz, rel)


def fit_two_mass(f_hz, H, std=None, kp=paper.INNER_KP_NS_M, ki=paper.INNER_KI_N_M,
                 sampling=SamplingModel(), rel_floor: float = 1e-3,
                 n_starts: int = 4) -> TwoMassFit:
    """Fit ``delay_s, M1, B1, M2, B2, k`` of ``Td R`` to the measured ``H(f)``."""
    f = np.asarray(f_hz, float)
    H = np.asarray(H, complex)
    std = np.full(H.shape, np.nan) if std is None else np.asarray(std, float)
    w = _weights(H, std, rel_floor)
    pi = PIController(kp, ki)
    red = fit_reduced(f, H, std, kp, ki, sampling, band_hz=min(8.0, f.max()))
    Mt, Bt = red.Mrn, red.Brn
    nominal = TwoMass()
    share_m = nominal.M2 / (nominal.M1 + nominal.M2)
    share_b = nominal.B2 / (nominal.B1 + nominal.B2)
    starts = []
    for fa in np.geomspace(6.0, min(60.0, 0.8 * f.max()), n_starts):
        for sm in (share_m, 0.5 * share_m):
            M2 = sm * Mt
            M1 = Mt - M2
            k = M2 * (2 * np.pi * fa) ** 2
            starts.append([M1, (1 - share_b) * Bt, M2, share_b * Bt, k])
    lo = [-10] * 5 + [0.0]
    hi = [20] * 5 + [0.05]

    def resid(th):
        return _residual(_two_mass_model(th, pi, f, sampling), H, w)

    best = None
    for s in starts:
        x0 = list(np.log(s)) + [min(max(red.delay_s, 0.0), 0.05)]
        res = optimize.least_squares(resid, x0, bounds=(lo, hi), x_scale='jac', max_nfev=20)
        if best is None or res.cost < best.cost:
            best = res
    best = optimize.least_squares(resid, best.x, bounds=(lo, hi), x_scale='jac',
                                  xtol=1e-12, ftol=1e-12, gtol=1e-12, max_nfev=2000)
    th = best.x
    M1, B1, M2, B2, k = np.exp(th[:5])
    model = _two_mass_model(th, pi, f, sampling)
    rel = float(np.sqrt(np.mean(np.abs(model / H - 1) ** 2)))
    se = standard_errors(best.jac, best.fun)
    std_errors = {name: float(se[i] * v) for i, (name, v) in
                  enumerate(zip(('M1', 'B1', 'M2', 'B2', 'k'), (M1, B1, M2, B2, k)))}
    std_errors['delay_s'] = float(se[5])
    return TwoMassFit(kp, ki, float(th[5]), float(M1), float(B1), float(M2), float(B2),
                      float(k), float(best.cost), rel, std_errors)


def standard_errors(jac, residual, rtol: float = 1e-10) -> np.ndarray:
    """
    Compute the standard errors of least-squares parameters from the Jacobian at the solution.

    ``cov = s^2 (J^T J)^-1`` with ``s^2 = |r|^2 / (m - n)`` the residual variance: the
    weights already divide by the measured noise, so ``s^2`` near 1 means the noise explains
    the misfit; more than 1 also charges the model error to the parameters (the honest
    reading when the robot is not exactly a two-mass system). For log-parameters the result
    is the relative standard error. It is linearised and takes the weights as exact; with
    the noise estimated from few periods it reads low (0.64-0.78 of the actual scatter of
    repeated fits with 10 periods, ``test_model_fit``), so read it as an order of magnitude.
    A parameter that loads on a direction the data do not fix (singular value of ``J``
    below ``rtol`` times the largest) gets ``inf``, not the pseudo-inverse's zero.
    """
    J = np.asarray(jac, float)
    m, n = J.shape
    s2 = float(np.dot(residual, residual)) / max(m - n, 1)
    _, sv, Vt = np.linalg.svd(J, full_matrices=False)
    fixed = sv > rtol * sv.max() if sv.size and sv.max() > 0 else np.zeros(n, bool)
    se = np.sqrt(s2 * ((Vt[fixed].T / sv[fixed]) ** 2).sum(axis=1))
    loose = np.abs(Vt[~fixed]).max(axis=0) > 1e-8 if (~fixed).any() else np.zeros(n, bool)
    se[loose] = np.inf
    return se


def model_response(fit: TwoMassFit, f_hz, sampling: SamplingModel | None = None):
    """
    Return the fitted ``Td R`` at ``f_hz``.

    Sampled like the measurement if ``sampling`` is given, else the continuous response.
    """
    tf = inner_loop_tf(fit.pi, fit.dynamics)
    if sampling is None:
        from dob_control.control.plant import freqresp
        return freqresp(tf, f_hz, fit.delay_s)
    return sampling.response(tf, f_hz, fit.delay_s)


def relative_errors(fit: TwoMassFit, truth: dict) -> dict:
    """``fitted/true - 1`` for each figure in ``truth`` (keys as in `TwoMassFit`)."""
    return {k: getattr(fit, k) / v - 1 for k, v in truth.items() if hasattr(fit, k)}
