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
