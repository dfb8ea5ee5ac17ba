r"""The drag of a castor with friction: a dry friction at its contact point. Pure NumPy.

The analytic model's castor carries load and transmits no force. A castor geom with friction
(``condim`` 3 or more) fixed to the chassis slides on the floor wherever the robot moves: MuJoCo
gives its contact a friction force in the floor plane, :math:`|\mathbf F| \le \mu_c N_c`
(elliptic cone), opposing the velocity of the contact point. At :math:`(x_c, y_c)` from P in the
body frame that velocity is

.. math:: \mathbf u = (v - \omega y_c,\ \omega x_c) = \mathbf J_c\,\boldsymbol\omega_{wheels},
          \qquad \mathbf J_c = \begin{pmatrix} \mathbf k_v - y_c\,\mathbf k_\omega \\ x_c\,\mathbf k_\omega \end{pmatrix},

with :math:`(v,\omega) = (\mathbf k_v, \mathbf k_\omega)\boldsymbol\omega_{wheels}` (Eq. (4)). Its force
acts on the wheel coordinates as :math:`\mathbf J_c^\top\mathbf F`; the lateral part is what the
wheels' side grip must also carry. :func:`ddmr_mj.core.friction.friction_impulse` solves it as a
disk with the other dry frictions. What it leaves out: the castor's rolling and torsional friction
(``condim`` 4 and 6), a swivel castor's own dynamics, and the change of the castor's load when the
robot accelerates (it uses the load at rest).
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from ddmr_mj.core.errors import DdmrError
from ddmr_mj.core.params import RobotParams


@dataclasses.dataclass(frozen=True)
class CastorDrag:
    """A castor's dry friction, for the analytic plant (``AnalyticPlant(..., castors=...)``).

    Attributes:
        friction: mu_c of the castor-floor contact [-].
        normal_force: N_c, the castor's load at rest [N].
        position: (x_c, y_c) of the contact point from P, along the heading and to the left [m].
    """

    friction: float
    normal_force: float
    position: tuple[float, float]

    def __post_init__(self):
        for name, value in (("friction", self.friction), ("normal force", self.normal_force)):
            if not (math.isfinite(value) and value >= 0):
                raise DdmrError(f"castor {name} must be a finite non-negative number, got {value}")
        if len(self.position) != 2 or not all(math.isfinite(c) for c in self.position):
            raise DdmrError(f"castor position takes two finite numbers (x_c, y_c) in m, got {self.position}")

    @property
    def drag(self) -> float:
        """mu_c N_c [N], the largest friction force of the castor."""
        return self.friction * self.normal_force

    def rows(self, params: RobotParams) -> np.ndarray:
        """J_c, (2, 2): the contact point's (forward, lateral) velocity per wheel speed [m/rad]."""
        x_c, y_c = self.position
        k_v, k_w = params.forward_kinematics
        return np.array([k_v - y_c * k_w, x_c * k_w])

    def describe(self) -> str:
        x_c, y_c = self.position
        return (
            f"castor drag: mu {self.friction:g} x load {self.normal_force:.3g} N = {self.drag:.3g} N at "
            f"({x_c:+.3f}, {y_c:+.3f}) m from P"
        )
