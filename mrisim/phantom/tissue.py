"""Brain tissue relaxation at 1.5 T and 3 T, and the spoiled gradient-echo contrast they give.

The spoiled gradient-echo (SPGR, FLASH) steady state of a tissue with proton
density ``PD``, relaxation times ``T1`` and ``T2`` (``T2`` stands in for
``T2*``: no field inhomogeneity is modelled), for repetition time ``TR``, flip
angle ``alpha`` and echo time ``TE``::

    S = PD sin(alpha) (1 - E1) / (1 - cos(alpha) E1) exp(-TE / T2),  E1 = exp(-TR / T1),

in units of the equilibrium magnetisation of pure water (``PD = 1``).

Values (:data:`TISSUES`; PD relative to water, times in ms):

- GM and WM T1 and T2: G. J. Stanisz et al., "T1, T2 relaxation and
  magnetization transfer in tissue at 3T", Magn. Reson. Med. 54:507-512
  (2005), Table 1 (in vivo human brain, at 1.5 T and 3 T): WM 884 / 72 ms at
  1.5 T and 1084 / 69 ms at 3 T; GM 1124 / 95 ms and 1820 / 99 ms.
- CSF T1: J. P. Rooney et al., "Magnetic field and tissue dependencies of
  human brain longitudinal 1H2O relaxation in vivo", Magn. Reson. Med.
  57:308-318 (2007): about 4.3 s, with no significant field dependence; CSF
  T2 about 2 s (a model value: CSF's T2 is long and uncertain, and at the
  default TE of a few ms it changes the signal by well under 1%).
- PD: the water content of N. J. Neeb, K. Zilles and N. J. Shah, "Fast
  quantitative mapping of absolute water content with full brain coverage",
  NeuroImage 31:1156-1168 (2006): about 0.69 in WM and 0.80 in GM; CSF 1.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal

__all__ = ["Tissue", "TISSUES", "FieldStrength", "spgr_signal", "Sequence", "T1_WEIGHTED"]

FieldStrength = Literal[1.5, 3.0]


@dataclass(frozen=True, kw_only=True)
class Tissue:
    """A tissue's proton density (relative to water) and relaxation times (ms)."""

    pd: float
    t1_ms: float
    t2_ms: float


#: The brain's tissue classes at each field strength (module docstring for sources).
TISSUES: dict[float, dict[str, Tissue]] = {
    1.5: {
        "gm": Tissue(pd=0.80, t1_ms=1124.0, t2_ms=95.0),
        "wm": Tissue(pd=0.69, t1_ms=884.0, t2_ms=72.0),
        "csf": Tissue(pd=1.00, t1_ms=4300.0, t2_ms=2000.0),
    },
    3.0: {
        "gm": Tissue(pd=0.80, t1_ms=1820.0, t2_ms=99.0),
        "wm": Tissue(pd=0.69, t1_ms=1084.0, t2_ms=69.0),
        "csf": Tissue(pd=1.00, t1_ms=4300.0, t2_ms=2000.0),
    },
}


@dataclass(frozen=True, kw_only=True)
class Sequence:
    """The parameters of a spoiled gradient echo that set the contrast.

    Attributes
    ----------
    tr_ms : float
        Repetition time (ms): in a radial scan, the time between spokes.
    flip_angle_deg : float
    te_ms : float
    """

    tr_ms: float
    flip_angle_deg: float
    te_ms: float


#: A T1-weighted default: 5 ms spokes (the scenario default), 15 degrees, TE 2 ms;
#: WM/GM signal about 1.4 at 3 T, CSF darkest.
T1_WEIGHTED = Sequence(tr_ms=5.0, flip_angle_deg=15.0, te_ms=2.0)


def spgr_signal(tissue: Tissue, sequence: Sequence) -> float:
    """The SPGR steady-state signal (module docstring), relative to water's M0."""
    e1 = math.exp(-sequence.tr_ms / tissue.t1_ms)
    alpha = math.radians(sequence.flip_angle_deg)
    steady = math.sin(alpha) * (1.0 - e1) / (1.0 - math.cos(alpha) * e1)
    return tissue.pd * steady * math.exp(-sequence.te_ms / tissue.t2_ms)
