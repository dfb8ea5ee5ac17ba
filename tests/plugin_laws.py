"""Laws of yours for tests/test_plugins.py: an outer and an inner law written on the contract (dd.OuterLaw, dd.InnerLaw)."""

import numpy as np

from ddmr_mj import OuterCommand, posture_error


class KanayamaOuter:
    """Kanayama et al. (1990): an outer law of yours beside the paper's."""

    def __init__(self, config):
        self.config = config

    def __call__(self, pose, reference_pose, reference_velocity):
        e = posture_error(pose, reference_pose)
        v_d, omega_d = reference_velocity.T
        v = v_d * np.cos(e[:, 2]) + 1.0 * e[:, 0]
        omega = omega_d + v_d * (4.0 * e[:, 1] + 2.0 * np.sin(e[:, 2]))
        return OuterCommand(np.column_stack([v, omega]), e, np.column_stack([e[:, 2], e[:, 0]]))


class ProportionalInner:
    """Computed torque with a proportional wheel-speed term: an inner law of yours."""

    def __init__(self, params, config):
        self.inertia = np.array(params.wheel_space_inertia)

    def __call__(self, wheel_speeds, reference_speeds, reference_accelerations):
        return (reference_accelerations + 50.0 * (reference_speeds - wheel_speeds)) @ self.inertia.T
