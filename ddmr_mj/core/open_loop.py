"""Open-loop wheel-torque profiles and the loop that drives a plant with them. Pure NumPy.

The validation (:mod:`ddmr_mj.studies.validation`) gives the same profiles to the analytic model
and to MuJoCo: both start from the same state and take the same torque at every step (held over
the timestep), through the :class:`~ddmr_mj.core.plant.Plant` interface.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable

import numpy as np

from ddmr_mj.core.budget import sample_count
from ddmr_mj.core.errors import DdmrError
from ddmr_mj.core.plant import Plant
from ddmr_mj.core.traces import Traces, record_divergence


@dataclasses.dataclass(frozen=True)
class Profile:
    """A named open-loop wheel-torque profile, scaled to a robot by ``torque_scale`` [N m]."""

    name: str
    description: str
    shape: Callable[[float, float], tuple[float, float]]  # (t [s], duration [s]) -> unit torques

    def torque(self, time: float, duration: float, torque_scale: float) -> np.ndarray:
        return torque_scale * np.asarray(self.shape(time, duration), dtype=float)


PROFILES = (
    Profile("step", "equal torque steps on both wheels", lambda t, T: (1.0, 1.0)),
    Profile("ramp", "torques ramping up, the right one faster", lambda t, T: (1.2 * t / T, 0.8 * t / T)),
    Profile(
        "sinusoid",
        "offset sinusoids a quarter period apart",
        lambda t, T: (0.75 + 0.75 * np.sin(2 * np.pi * 0.5 * t), 0.75 + 0.75 * np.cos(2 * np.pi * 0.5 * t)),
    ),
    Profile("turning", "a strong right, weak left torque: a spiral", lambda t, T: (0.6, 0.1)),
    Profile(
        "reversal",
        "full forward, then full reverse at half time",
        lambda t, T: (1.0, 1.0) if t < T / 2 else (-1.0, -1.0),
    ),
)


def default_torque_scale(params, com_height: float | None = None, support: tuple[float, float] | None = None) -> float:
    """A wheel torque [N m] that keeps the wheels rolling and the robot on its wheels.

    A third of the smaller of (i) what friction mu = 1 carries with half the weight on each wheel,
    mu N R, and (ii), given the COM height h [m] above the floor, the torque whose acceleration
    tips the robot over an edge of what it stands on. ``support`` (x_rear, x_front) [m] along the
    heading from P spans the wheels' contact line (0) and the castors' contacts
    (:func:`ddmr_mj.mj.analysis.support_span`); accelerating, the robot pitches back over x_rear,
    braking forward over x_front. Moments about the edge x_e of gravity (the chassis' COM at a, the
    wheels at 0, total mass m) against inertia and the wheels' spin at acceleration A:
    g |m_c a - m x_e| = (m h + 2 I_w / R) A. Without ``support``: one castor on the COM's side, the
    edge is the wheels' line and the moment m_c g |a| (0 for a COM over the axle: give the support).
    """
    g = 9.81
    radius = params.wheel_radius
    limit = 0.5 * params.total_mass * g * radius
    if com_height is not None and com_height > 0:
        m_c, a, m = params.chassis_mass, params.com_offset, params.total_mass
        if support is None:
            holding = m_c * g * abs(a)  # [N m], the moment of the weight that holds the robot down
        else:  # written so that an edge at 0 gives the bits m_c g |a| gives
            rear, front = min(support[0], 0.0), max(support[1], 0.0)
            holding = min(m_c * g * a - m * g * rear, m * g * front - m_c * g * a)
            if not holding > 0:
                raise DdmrError(
                    f"the robot's weight acts outside what it stands on (from {rear:g} to {front:g} m along "
                    f"its heading, the chassis' COM at {a:g} m): it cannot stand on its wheels and castors"
                )
        tipping = holding / (m * com_height + 2 * params.wheel_spin_inertia / radius)
        effective_mass = m + 2 * params.wheel_spin_inertia / radius**2
        limit = min(limit, 0.5 * effective_mass * tipping * radius)
    return limit / 3.0


def run_open_loop(
    plant: Plant, profiles: list[Profile], *, duration: float, torque_scale: float, measure_slip: bool = False
) -> Traces:
    """Drive ``plant`` (batch = one robot per profile) open loop for ``duration`` [s] from rest at the origin.

    ``torque_scale`` [N m] multiplies each profile's unit torques; a negative one drives backward.
    """
    if plant.batch_size != len(profiles):
        raise DdmrError(f"plant batch {plant.batch_size} does not match {len(profiles)} profiles")
    if not duration > 0:
        raise DdmrError(f"duration must be positive, got {duration}")
    steps = sample_count(duration, plant.timestep) - 1
    plant.reset(np.zeros(3))
    time = np.arange(steps + 1) * plant.timestep
    pose = np.empty((steps + 1, plant.batch_size, 3))
    speeds = np.empty((steps + 1, plant.batch_size, 2))
    torque = np.empty((steps + 1, plant.batch_size, 2))
    slip = np.zeros((steps + 1, plant.batch_size, 2)) if measure_slip else None
    pose[0], speeds[0] = plant.pose, plant.wheel_speeds
    for k in range(steps):
        torque[k] = [p.torque(time[k], duration, torque_scale) for p in profiles]
        plant.step(torque[k])
        pose[k + 1], speeds[k + 1] = plant.pose, plant.wheel_speeds
        if measure_slip:
            slip[k + 1] = plant.wheel_slip()
    torque[-1] = torque[-2]
    traces = Traces(time, pose, speeds, torque, plant.diverged_at, slip=slip)
    record_divergence(traces, plant)
    return traces
