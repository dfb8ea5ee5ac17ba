r"""The scrub of wide tyres: the yaw moment a cylinder's contact line opposes a turn with. Pure NumPy.

MuJoCo collides a cylinder lying on a plane at the two ends of its contact line, so a tyre of
width :math:`w` touches the floor at two points :math:`\pm w/2` along its axle, each with its own
friction (``docs/derivation.md``, "Scrub of wide tyres"). When the robot yaws at :math:`\omega`,
the two points of one rigid tyre move forward at speeds that differ by :math:`\omega w`, so they
cannot both roll: they slide in opposite directions at :math:`\pm\omega w/2` about the wheel's
rolling speed, and their friction forces, :math:`\mp\mu N_{1,2}`, form a couple

.. math:: M_{tyre} = \mu N_1 \tfrac{w}{2} + \mu N_2 \tfrac{w}{2} = \tfrac12\mu N w ,

whatever the split :math:`N_1 + N_2 = N` of the wheel's load across the width. For the robot,
:math:`M_s = \tfrac12\mu (w_r N_r + w_l N_l)` (:math:`w = 0` for a point-contact tyre) opposes the yaw rate: a dry friction on :math:`\omega`
with limit :math:`M_s`, set-valued at :math:`\omega = 0` (the robot does not turn while the yaw
moment of the wheel forces stays below :math:`M_s`). MuJoCo's soft friction reaches the full
force at a slip of :math:`f R_f / b`, a yaw rate of order 1e-3 rad/s for the shipped tyres, so the
Coulomb limit is the regime the model covers; below it MuJoCo's scrub is viscous.

In Coulomb's law a tyre that also transmits a traction force :math:`F` would have to let one
point stick and the couple would shrink to :math:`\tfrac{w}{2}(\mu N - |F|)^+`; MuJoCo does not do
that: measured on the paper's robot with 3 and 8 cm tyres, the constant couple follows MuJoCo's
yaw (spinning at 1.2-2x the stick limit: the same heading to 0.01 rad after 3 s) and the
traction-reduced one does not (its turning-profile gap 7.7 % and 24 % instead of 0.87 % and
2.3 %), so the couple is kept constant.

What the couple leaves out: the net force :math:`\mu(N_{in} - N_{out})` of each tyre when its two
points carry unequal load, which adds a yaw moment :math:`\pm 2 L \mu \Delta N`; it is zero for a
symmetric load and changes sign with the turn.
"""

from __future__ import annotations

import dataclasses
import math

from ddmr_mj.core.errors import DdmrError


def scrub_moment(friction: float, tyre_width: float, wheel_loads) -> float:
    """M_s = mu w (N_r + N_l) / 2 [N m], for friction mu [-], tyre width w [m], wheel loads N [N]."""
    loads = [float(n) for n in wheel_loads]
    for name, value in (("friction", friction), ("tyre width", tyre_width), *(("wheel load", n) for n in loads)):
        if not (math.isfinite(value) and value >= 0):
            raise DdmrError(f"scrub {name} must be a finite non-negative number, got {value}")
    return 0.5 * friction * tyre_width * sum(loads)


@dataclasses.dataclass(frozen=True)
class TyreScrub:
    """The scrub of a robot's tyres, for the analytic plant (``AnalyticPlant(..., scrub=...)``).

    Attributes:
        friction: mu of the tyre-floor contact [-].
        tyre_widths: w of the (right, left) tyre [m]; 0 for a point-contact tyre.
        wheel_loads: normal force N on the (right, left) tyre [N].
    """

    friction: float
    tyre_widths: tuple[float, float]
    wheel_loads: tuple[float, float]

    def __post_init__(self):
        if len(self.tyre_widths) != 2 or len(self.wheel_loads) != 2:
            raise DdmrError("scrub takes two tyre widths and two wheel loads (right, left)")
        for width, load in zip(self.tyre_widths, self.wheel_loads):
            scrub_moment(self.friction, width, [load])  # checks the numbers

    @property
    def moment(self) -> float:
        """The couple of both tyres, mu (w_r N_r + w_l N_l) / 2 [N m]."""
        return sum(scrub_moment(self.friction, w, [n]) for w, n in zip(self.tyre_widths, self.wheel_loads))

    def describe(self) -> str:
        widths = " / ".join(f"{w * 1e3:.0f}" for w in self.tyre_widths)
        return (
            f"tyre scrub: {widths} mm cylinders, mu {self.friction:g}, loads "
            f"{self.wheel_loads[0]:.3g} / {self.wheel_loads[1]:.3g} N: a dry yaw friction of {self.moment:.4g} N m"
        )
