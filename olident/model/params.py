"""Parameters of the arm and the line, with the paper's values as defaults (docs/model.md §1)."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

G = 9.80665  # m/s²


@dataclass(frozen=True)
class Arm:
    """The planar forearm: point masses m2, m3 at the ends of links l2, l3 (docs/model.md §3)."""
    m0: float = 6.6    # total robot mass, kg
    m2: float = 0.7    # kg
    m3: float = 0.7    # kg
    l2: float = 0.2    # m
    l3: float = 0.2    # m
    g: float = G


@dataclass(frozen=True)
class Line:
    """The line under the robot as one SDOF: m·ÿ + c·ẏ + k·y = f."""
    k: float = 6468.0   # N/m
    c: float = 12.54    # N·s/m
    mass: float = 6.6   # kg

    @property
    def omega_n(self) -> float:
        return float(np.sqrt(self.k / self.mass))

    @property
    def zeta(self) -> float:
        return float(self.c / (2 * np.sqrt(self.k * self.mass)))

    @property
    def omega_d(self) -> float:
        return self.omega_n * float(np.sqrt(1 - self.zeta ** 2))

    @property
    def period(self) -> float:
        """Damped period 2π/ωd, s."""
        return 2 * np.pi / self.omega_d

    def static_deflection(self, load_N: float) -> float:
        return load_N / self.k
