"""The MuJoCo robot's contact and solver settings a sweep may vary (``--contact.*``)."""

from __future__ import annotations

import dataclasses
import math

from ddmr_mj.core.errors import DdmrError
from ddmr_mj.core.schema import setting


@dataclasses.dataclass(frozen=True)
class ContactConfig:
    """The MuJoCo robot's contact and solver settings a sweep may vary (none: the MJCF's own)."""

    wheel_friction: float | None = setting(None, "tyre-floor sliding friction [-]")
    castor_friction: float | None = setting(None, "castor sliding friction [-] (positive: condim 3)")
    solref: tuple[float, float] | None = setting(None, "TIMECONST,DAMPRATIO of wheel and castor contacts")
    solimp: tuple[float, float, float] | None = setting(None, "DMIN,DMAX,WIDTH of wheel and castor contacts")
    noslip_iterations: int | None = setting(None, "MuJoCo's no-slip iterations")
    integrator: str | None = setting(None, "euler, implicit, implicitfast or rk4")

    def __post_init__(self):
        for name in ("wheel_friction", "castor_friction"):
            value = getattr(self, name)
            if value is not None and not (value >= 0 and math.isfinite(value)):
                raise DdmrError(f"contact {name.replace('_', ' ')} must be a non-negative number, got {value}")
        if self.wheel_friction == 0:
            raise DdmrError("contact wheel friction must be positive")
        if self.solref is not None and (len(self.solref) != 2 or not all(math.isfinite(v) for v in self.solref)):
            raise DdmrError(f"contact solref takes two finite numbers, got {self.solref}")
        if self.solimp is not None and (len(self.solimp) != 3 or not all(0 <= v for v in self.solimp)):
            raise DdmrError(f"contact solimp takes three non-negative numbers DMIN,DMAX,WIDTH, got {self.solimp}")
        if self.noslip_iterations is not None and self.noslip_iterations < 0:
            raise DdmrError(f"contact noslip iterations must be non-negative, got {self.noslip_iterations}")
        if self.integrator is not None and self.integrator not in ("euler", "implicit", "implicitfast", "rk4"):
            raise DdmrError(f"unknown integrator {self.integrator!r}; choose from euler, implicit, implicitfast, rk4")
