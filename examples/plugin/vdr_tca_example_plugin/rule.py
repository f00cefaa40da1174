"""The rule of ``nasch-a`` against the kernel interface 1 (engine.kernels.plugin): one vehicle of a
parallel update. prm = (p, a), the model's own parameters in order."""

import numpy as np
from numba import njit

from engine.kernels.plugin import uniform


@njit(nogil=True, cache=True)
def rule(i, v, g, v_lead, g_lead, aux, vmax, prm, noise, n):
    speed = min(v + np.int64(prm[1]), g, vmax)  # R1: up to a faster, never beyond the gap or vmax
    if speed > 0 and uniform(noise, i, 0) < prm[0]:  # R2: the noise (draw 0 of the vehicle)
        speed -= 1
    return speed
