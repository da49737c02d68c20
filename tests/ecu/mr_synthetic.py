"""Synthetic MR damper coefficients with known values, for the model and fit tests."""

from __future__ import annotations

import numpy as np


def synthetic_arrays(generic: bool = False) -> tuple[np.ndarray, np.ndarray]:
    """(3, 8) coefficient arrays (rows b, c, d) of both loops of a plausible MR damper.

    Per loop F = c0(I) v + Fy(I) P((v + s vh) / v0), with P(x) = x (15 + x^2) / (15 + 6 x^2)
    the [3/2] Pade approximant of tanh, s = +1 (upper) or -1 (lower), c0 = 600 + 250 I
    N s/m, Fy = 150 + 500 I + 30 I^2 N, v0 = 0.1 m/s, vh = 0.01 m/s. Written over the common
    denominator u^2 + 2.5 v0^2 (u = v + s vh) this is exactly of the form of eq. 4.1.
    ``generic`` adds small current-dependent terms to a6 and a7 (nonzero b6, c6, b7, c7).
    """
    v0, vh = 0.1, 0.01
    c0 = np.array([0.0, 250.0, 600.0])  # (I^2, I, 1) weights
    k = np.array([30.0, 500.0, 150.0]) / (6 * v0)  # Fy / (6 v0)
    loops = []
    for s in (1.0, -1.0):
        d6 = 2 * s * vh
        d7 = vh**2 + 2.5 * v0**2
        arr = np.zeros((3, 8))
        arr[:, 0] = k * (s * vh**3 + 15 * v0**2 * s * vh)
        arr[:, 1] = c0 * d7 + k * (3 * vh**2 + 15 * v0**2)
        arr[:, 2] = c0 * d6 + k * 3 * s * vh
        arr[:, 3] = c0 + k
        arr[2, 6] = d6
        arr[2, 7] = d7
        if generic:
            arr[0, 6], arr[1, 6] = 1e-4 * s, 2e-3 * s
            arr[0, 7], arr[1, 7] = 4e-4, 2e-3
        loops.append(arr)
    return loops[0], loops[1]
