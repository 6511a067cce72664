"""
Exact zero-order-hold map of a continuous linear system over one interval.

For ``x' = A x + B u`` with ``u`` held constant over ``h`` seconds::

    x(t + h) = Phi x(t) + Gamma u,    Phi = e^{A h},    Gamma = int_0^h e^{A s} ds B

both from one matrix exponential of the augmented matrix ``[[A, B], [0, 0]] h`` (its
upper blocks are ``Phi`` and ``Gamma``). Used wherever a held input is discretised exactly:
the sampled-data fit (`model_fit`), the sampled DOB loop (`sampled_loop`) and the emulator's
axis dynamics (``robot_emulator.axis_dynamics``); docs/reference.md §1.1 and §3.
"""
from __future__ import annotations

import numpy as np
from scipy.linalg import expm


def zoh_map(A, B, h: float) -> tuple[np.ndarray, np.ndarray]:
    """
    Return ``(Phi, Gamma)`` of the held input over ``h`` seconds.

    Parameters
    ----------
    A : (n, n) array_like
        State matrix, 1/s.
    B : (n, m) array_like
        Input matrix.
    h : float
        Length of the hold, s.

    Returns
    -------
    Phi : (n, n) ndarray
        ``e^{A h}``.
    Gamma : (n, m) ndarray
        ``int_0^h e^{A s} ds B``.

    """
    A = np.asarray(A, float)
    B = np.asarray(B, float)
    n, m = B.shape
    aug = np.zeros((n + m, n + m))
    aug[:n, :n] = A
    aug[:n, n:] = B
    E = expm(aug * h)
    return E[:n, :n].copy(), E[:n, n:].copy()


def delayed_hold_map(A, B, T: float, frac: float):
    """
    Return the one-period map of a held input delayed by a fraction of the period.

    With the input held over each period ``T`` and delayed by ``m T + frac`` (``0 <= frac <
    T``), the state at the sampling instants moves by (docs/reference.md §3)::

        x[k+1] = Phi x[k] + Gamma0 u[k-m] + Gamma1 u[k-m-1]
        Gamma0 = int_0^{T-frac} e^{A s} ds B,   Gamma1 = e^{A (T-frac)} int_0^frac e^{A s} ds B

    Parameters
    ----------
    A, B : array_like
        State and input matrices.
    T : float
        Period, s.
    frac : float
        Fraction of the delay beyond whole periods, s (0 for a whole number of periods).

    Returns
    -------
    Phi, Gamma0, Gamma1 : ndarray
        ``e^{A T}`` and the two input matrices (``Gamma1`` zero when ``frac`` is 0).

    """
    Phi0, G0 = zoh_map(A, B, T - frac)
    if frac > 0:
        Phif, Gf = zoh_map(A, B, frac)
        return Phi0 @ Phif, G0, Phi0 @ Gf
    return Phi0, G0, np.zeros_like(G0)
