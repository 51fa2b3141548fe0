"""Feed-forward of a tether's base length l_u10 (Eq. 4.6) from the statics equilibria.

At a fixed pointing l_u10 is the equilibrium's unstretched length. While re-pointing, the
statics server has solved the equilibrium at the new CP; the base length then blends the
lengths anchored at the previous and at the new equilibrium by the setpoint's progress between
their CPs, so the PID acts only on what the statics does not predict. Anchoring an equilibrium
at a setpoint adds the change of the straight winch-to-setpoint distance since its CP (the
chord change alone misses the stretch and sag change, metres here; the blend carries them).
"""

from __future__ import annotations

import math

import numpy as np


def _angle(u: np.ndarray, v: np.ndarray) -> float:
    c = float(u @ v / (np.linalg.norm(u) * np.linalg.norm(v)))
    return math.acos(max(-1.0, min(1.0, c)))


class FeedForward:
    """The base length of one tether from the newest equilibria (cp, length) it has heard."""

    def __init__(self, winch_position):
        self.winch = np.asarray(winch_position, dtype=float)
        self.equilibrium = None  # newest (cp, length)
        self.previous = None  # the one before it, while re-pointing from it

    def add(self, cp, length: float) -> None:
        """A new equilibrium; a repeat of the newest (same CP) only updates its length."""
        cp = np.asarray(cp, dtype=float)
        if self.equilibrium is None or np.linalg.norm(cp - self.equilibrium[0]) > 1e-9:
            self.previous = self.equilibrium
        self.equilibrium = (cp, float(length))

    def anchored(self, eq, setpoint) -> float:
        """An equilibrium's length plus the change of the straight winch-to-setpoint distance
        since its CP (exactly its length when the setpoint is its CP)."""
        cp, L = eq
        return L + float(np.linalg.norm(setpoint - self.winch) - np.linalg.norm(cp - self.winch))

    def base_length(self, setpoint) -> float:
        """l_u10 for the desired CP ``setpoint``; once the setpoint reaches the newest
        equilibrium's CP the previous one is dropped."""
        setpoint = np.asarray(setpoint, dtype=float)
        if self.previous is None:
            return self.anchored(self.equilibrium, setpoint)
        a, b = self.previous[0], self.equilibrium[0]
        total = _angle(a, b)
        s = 1.0 if total <= 0 else min(1.0, _angle(a, setpoint) / total)
        if s >= 1.0:
            self.previous = None
            return self.anchored(self.equilibrium, setpoint)
        return (1 - s) * self.anchored(self.previous, setpoint) + s * self.anchored(self.equilibrium, setpoint)
