"""Parameters of the arm and the line, with the paper's values as defaults (docs/model.md §1)."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from olident.constants import (
    PAPER_C_NS_M,
    PAPER_K_N_M,
    PAPER_L2_M,
    PAPER_L3_M,
    PAPER_M2_KG,
    PAPER_M3_KG,
    PAPER_MASS_KG,
    G,
)


@dataclass(frozen=True)
class Arm:
    """The planar forearm: point masses m2, m3 at the ends of links l2, l3 (docs/model.md §3)."""
    m0: float = PAPER_MASS_KG   # total robot mass, kg
    m2: float = PAPER_M2_KG     # kg
    m3: float = PAPER_M3_KG     # kg
    l2: float = PAPER_L2_M      # m
    l3: float = PAPER_L3_M      # m
    g: float = G


@dataclass(frozen=True)
class Line:
    """The line under the robot as one SDOF: m·ÿ + c·ẏ + k·y = f."""
    k: float = PAPER_K_N_M     # N/m
    c: float = PAPER_C_NS_M    # N·s/m
    mass: float = PAPER_MASS_KG  # kg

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
