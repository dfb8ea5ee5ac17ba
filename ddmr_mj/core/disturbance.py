"""The paper's disturbances (Sec. 4), as wheel-torque samples on the simulation grid. Pure NumPy.

* random Gaussian torque on both wheels from ``start`` (Fig. 4): independent N(0, std^2) draws per
  wheel, held for ``period`` seconds each (zero-order hold, like a sampled noise source);
* model uncertainty rho = amplitude sin(frequency t) [N m] on both wheels for the whole run
  (paper-notes: the paper gives rho but not where it enters; we add it to the wheel torques).

On another robot the same N m may be more than its motors can cancel (the TurtleBot's motor limit
is 0.116 N m against the 0.2 N m std): :func:`for_robot` sizes the disturbance for the robot when
the configuration asks for it (``scaling="inertia"``), and the reports state the factor.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from ddmr_mj.core.errors import DdmrError
from ddmr_mj.core.params import RobotParams, paper_table1
from ddmr_mj.core.registry import Registry
from ddmr_mj.core.schema import setting

DISTURBANCE_SCALINGS = Registry(
    "disturbance scaling",
    {
        "none": "the configured N m, whatever the robot",
        "inertia": "x the robot's wheel-space inertia / Table 1's: the same wheel accelerations",
    },
)


@dataclasses.dataclass(frozen=True)
class DisturbanceConfig:
    """Fig. 4's Gaussian torque and the model uncertainty rho; sizes are ours (paper-notes 24, 25)."""

    std: float = setting(0.2, "Gaussian torque std per wheel [N m]")
    start: float = setting(5.0, "Gaussian torque from this time on [s]")
    period: float = setting(0.01, "hold time of each Gaussian draw [s]")
    uncertainty_amplitude: float = setting(0.1, "amplitude of rho = A sin(w t) on both wheels [N m]")
    uncertainty_frequency: float = setting(20.0, "frequency w of rho [rad/s]")
    scaling: str = setting(
        "none",
        "size on another robot: none (the N m above), inertia (x the robot's wheel-space inertia / Table 1's, "
        "the same wheel accelerations as on the paper's robot)",
    )

    def describe(self) -> str:
        """The disturbance in words, for figure titles and reports."""
        scaled = "" if self.scaling == "none" else f", scaled by {self.scaling}"
        return (
            f"Gaussian torque std {self.std:g} N m from t = {self.start:g} s (held {self.period * 1e3:g} ms), "
            f"rho = {self.uncertainty_amplitude:g} sin({self.uncertainty_frequency:g} t) N m{scaled}"
        )

    def __post_init__(self):
        for name in ("std", "start", "uncertainty_amplitude", "uncertainty_frequency"):
            if not getattr(self, name) >= 0:
                raise DdmrError(f"disturbance {name} must be non-negative, got {getattr(self, name)}")
        if not self.period > 0:
            raise DdmrError(f"disturbance period must be positive, got {self.period}")
        DISTURBANCE_SCALINGS.check(self.scaling)


def for_robot(config: DisturbanceConfig, params: RobotParams) -> tuple[DisturbanceConfig, float]:
    """(the disturbance sized for ``params``, its factor on the configured N m).

    ``"inertia"`` multiplies both torques by M_11 / M_11 of Table 1's robot (the diagonal of the
    wheel-space inertia of Eqs. (10)-(11)), so that they disturb the wheel accelerations as much as
    the paper's disturbance does on the paper's robot (0.0144 for the TurtleBot, 1.32 for the
    Pioneer, 1 for the paper's own). ``"none"`` keeps the configured N m.
    """
    if config.scaling == "none":
        return config, 1.0
    factor = float(params.wheel_space_inertia[0, 0] / paper_table1().wheel_space_inertia[0, 0])
    scaled = dataclasses.replace(
        config, std=config.std * factor, uncertainty_amplitude=config.uncertainty_amplitude * factor, scaling="none"
    )
    return scaled, factor


def disturbance_samples(
    config: DisturbanceConfig, time: np.ndarray, rng: np.random.Generator
) -> tuple[np.ndarray, np.ndarray]:
    """(Gaussian part, uncertainty part), each (T, 2) [N m], at ``time`` (T,) [s]."""
    time = np.asarray(time, dtype=float)
    hold = np.floor(np.maximum(time - config.start, 0.0) / config.period + 1e-9).astype(int)
    draws = (
        rng.normal(0.0, config.std, size=(int(hold.max(initial=0)) + 1, 2))
        if config.std > 0
        else np.zeros((int(hold.max(initial=0)) + 1, 2))
    )
    gaussian = np.where((time >= config.start - 1e-12)[:, None], draws[hold], 0.0)
    rho = config.uncertainty_amplitude * np.sin(config.uncertainty_frequency * time)
    return gaussian, np.repeat(rho[:, None], 2, axis=1)
