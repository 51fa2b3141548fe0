"""Fixed-step RK4 (thesis Section 4.1) and the choice of its step from the stiffest mode.

The time scheme knows nothing of the physics (MoorDyn's Time.hpp style): ``rk4_step(f, t, y, h)``.

Stability limit. RK4 is stable for h*lambda inside the region |R(z)| <= 1 with
R(z) = 1 + z + z^2/2 + z^3/6 + z^4/24; on the negative real axis that is h |lambda| <= 2.785,
on the imaginary axis h |lambda| <= 2.828. ``stable_step`` linearises the model about a state
(finite-difference Jacobian of the right-hand side, 180 x 180), takes its eigenvalues and
returns the largest h that keeps every one inside the region.

Which mode limits it: the leash's middle node. It carries half of each 50 m leash segment
(m = 0.2258 kg/m x 50 m = 11.3 kg) between two segments with the internal damping of Eq. 4.3
(C_v = 10 000 N s/m each) and stiffness EA / l0 = 4.48e6 / 50 = 89.6 kN/m each. The mode is
over-damped (c^2 = 4e8 >> 4 k m = 4e6), with its fast root near -2 C_v / m = -1770 1/s, so
h_max ~ 2.785 / 1770 = 1.57 ms. The main-tether nodes (29 kg, 34 kN/m) allow about 2 ms.
With ``stability_safety`` = 0.7 and a 10 ms controller period this gives h = 1 ms.
"""

from __future__ import annotations

import math

import numpy as np


def rk4_step(f, t: float, y: np.ndarray, h: float) -> np.ndarray:
    k1 = f(t, y)
    k2 = f(t + 0.5 * h, y + (0.5 * h) * k1)
    k3 = f(t + 0.5 * h, y + (0.5 * h) * k2)
    k4 = f(t + h, y + h * k3)
    return y + (h / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4)


def rk4_amplification(z):
    return 1 + z + z * z / 2 + z ** 3 / 6 + z ** 4 / 24


def rk4_boundary_radius(angle: np.ndarray) -> np.ndarray:
    """|z| where the ray z = r exp(i angle) leaves the RK4 stability region (angle in [pi/2, pi])."""
    direction = np.exp(1j * np.asarray(angle))
    lo = np.full(direction.shape, 1e-9)
    hi = np.full(direction.shape, 4.0)
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        inside = np.abs(rk4_amplification(mid * direction)) <= 1.0
        lo = np.where(inside, mid, lo)
        hi = np.where(inside, hi, mid)
    return lo


def jacobian(f, t: float, y: np.ndarray, scale: float = 1e-6) -> np.ndarray:
    """Central-difference Jacobian of f at (t, y)."""
    n = y.size
    J = np.empty((n, n))
    for j in range(n):
        h = scale * max(1.0, abs(y[j]))
        yp, ym = y.copy(), y.copy()
        yp[j] += h
        ym[j] -= h
        J[:, j] = (f(t, yp) - f(t, ym)) / (2 * h)
    return J


def stable_step(f, t: float, y: np.ndarray) -> tuple[float, complex]:
    """(h_max, limiting eigenvalue) of RK4 for the linearisation of f about y."""
    lam = np.linalg.eigvals(jacobian(f, t, y))
    lam = lam[np.abs(lam) > 1e-6]
    # Modes with Re > 0 (if any) are physical instabilities, not a step-size matter.
    lam = lam[lam.real <= 1e-9 * np.abs(lam)]
    if lam.size == 0:
        return math.inf, 0j
    angle = np.clip(np.abs(np.angle(lam)), np.pi / 2, np.pi)
    h = rk4_boundary_radius(angle) / np.abs(lam)
    k = int(np.argmin(h))
    return float(h[k]), complex(lam[k])


def step_for_period(h_max: float, safety: float, period: float) -> tuple[float, int]:
    """The largest step <= safety * h_max that divides the controller period: (h, steps/period)."""
    n = max(1, math.ceil(period / (safety * h_max) - 1e-12))
    return period / n, n
