"""Test excitations shared by the unit and the integration tests (no ROS)."""
import numpy as np


def multisine(N, lines, rms):
    """Schroeder-phased multisine, one period of N samples, on the given DFT lines."""
    K = len(lines)
    phases = -np.pi * np.arange(K) * (np.arange(K) + 1) / K
    k = np.arange(N)
    x = sum(np.cos(2 * np.pi * ln * k / N + ph) for ln, ph in zip(lines, phases))
    return x * rms / np.std(x)
