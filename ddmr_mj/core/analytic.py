r"""The analytic (Lagrange) model of the robot: pure NumPy, no MuJoCo.

Wheel-space dynamics, Eqs. (10)-(11), with an additive torque disturbance d:

.. math:: \mathbf M \dot{\boldsymbol\omega} + \mathbf C(\boldsymbol\omega) = \boldsymbol\tau + \mathbf d,
          \qquad \boldsymbol\omega = (\omega_r, \omega_l),

and the kinematics of P, Eqs. (3)-(4): :math:`\dot x = v\cos\theta`, :math:`\dot y = v\sin\theta`,
:math:`\dot\theta = \omega`, with :math:`(v, \omega) = \mathbf K \boldsymbol\omega`.

Three Coriolis terms are implemented, because the paper's are not the derived one
(``docs/derivation.md``, ``docs/paper-notes.md``):

* ``"derived"``: :math:`\mathbf C = c\,(\omega_r-\omega_l)\,(\omega_l, -\omega_r)`,
  :math:`c = R^3 m_c a/(4L^2)`; does no work, as a Coriolis term must;
* ``"eq10"``: Eqs. (10)-(11) as printed, the same form with :math:`V = 2c`;
* ``"eq33"``: the state-space form (33) as printed, equivalent to
  :math:`\mathbf C = V\,(\omega_r-\omega_l)\,(\omega_r, -\omega_l)`, which injects energy.

The MuJoCo robot follows ``"derived"`` (``tests/test_structure.py``, ``experiments.validate``).

A robot file's joint damping, friction loss and actuator torque range
(:class:`~ddmr_mj.core.joint_terms.WheelJointTerms`), the scrub of cylinder tyres
(:class:`~ddmr_mj.core.scrub.TyreScrub`) and the drag of a castor with friction
(:class:`~ddmr_mj.core.castor.CastorDrag`) make the *extended* model; without them the plant is
the paper's ideal one.
"""

from __future__ import annotations

import math

import numpy as np

from ddmr_mj.core import kernels
from ddmr_mj.core.castor import CastorDrag
from ddmr_mj.core.errors import DdmrError
from ddmr_mj.core.friction import DryFriction, stuck_target
from ddmr_mj.core.joint_terms import WheelJointTerms
from ddmr_mj.core.kernels import kernel
from ddmr_mj.core.matched import matched_rows, matched_terms
from ddmr_mj.core.motor import DCMotor
from ddmr_mj.core.params import RobotParams, apply_2x2
from ddmr_mj.core.plant import BAD_TORQUE, MAX_VALUE, as_batch, check_timestep, mark_diverged, torque_input
from ddmr_mj.core.registry import Registry
from ddmr_mj.core.scrub import TyreScrub

CORIOLIS_MODELS = Registry(
    "Coriolis model",
    {
        "derived": "c (w_r - w_l) (w_l, -w_r), c = R^3 m_c a / (4 L^2): the Lagrangian's",
        "eq10": "Eqs. (10)-(11) as printed: the same form with V = 2c",
        "eq33": "Eq. (33) as printed: V (w_r - w_l) (w_r, -w_l), which does work",
    },
)

INTEGRATORS = Registry(
    "integrator",
    {
        "rk4": "fixed-step RK4 of Eqs. (10)-(11) and (3)-(4): the paper's model, integrated accurately",
        "mujoco": "MuJoCo's scheme at its timestep: semi-implicit Euler, rolling held at each step's start (core/matched.py)",
    },
)


def coriolis_torque(params: RobotParams, wheel_speeds: np.ndarray, model: str = "derived") -> np.ndarray:
    """C(omega) [N m], shape (..., 2), for wheel speeds [rad/s] of shape (..., 2)."""
    right, left = wheel_speeds[..., 0], wheel_speeds[..., 1]
    difference = right - left
    torque = np.empty(np.shape(wheel_speeds))
    if model == "derived" or model == "eq10":
        coefficient = params.coriolis_coefficient if model == "derived" else params.paper_coriolis_coefficient
        torque[..., 0], torque[..., 1] = left, -right
    elif model == "eq33":
        coefficient = params.paper_coriolis_coefficient
        torque[..., 0], torque[..., 1] = right, -left
    else:
        CORIOLIS_MODELS.check(model)
    torque *= coefficient * difference[..., None]
    return torque


def body_velocities(params: RobotParams, wheel_speeds: np.ndarray) -> np.ndarray:
    """(v [m/s], omega [rad/s]) of P from wheel speeds, Eq. (4); shape (..., 2)."""
    return apply_2x2(params.forward_kinematics, wheel_speeds)


@kernel
def _derivative_row(state, torque_r, torque_l, kinematics, inverse_inertia, coefficient, eq33, damping_r, damping_l):
    """d/dt of one robot's state (x, y, theta, w_r, w_l) under wheel torque (tau_r, tau_l) [N m]:
    the kinematics (3)-(4) and d(omega)/dt = M^-1 (tau - C(omega) - B omega), B the diagonal
    ``damping`` (NaN: none, the ideal model's B = 0)."""
    theta, right, left = state[2], state[3], state[4]
    k00, k01, k10, k11 = kinematics
    linear = k00 * right + k01 * left
    coriolis_r, coriolis_l = kernels.coriolis(right, left, coefficient, eq33)
    net_r, net_l = torque_r - coriolis_r, torque_l - coriolis_l
    if damping_r == damping_r:  # NaN: no damping term (the ideal model)
        net_r, net_l = net_r - damping_r * right, net_l - damping_l * left
    i00, i01, i10, i11 = inverse_inertia
    acceleration_r, acceleration_l = kernels.apply_2x2(i00, i01, i10, i11, net_r, net_l)
    return np.array(
        (linear * math.cos(theta), linear * math.sin(theta), k10 * right + k11 * left, acceleration_r, acceleration_l)
    )


@kernel
def _rk4_rows(states, torque, h, kinematics, inverse_inertia, coefficient, eq33, damping_r, damping_l):
    """One RK4 step of every robot under its torque held over the step (``torque`` (batch, 2))."""
    out = np.empty_like(states)
    terms = (kinematics, inverse_inertia, coefficient, eq33, damping_r, damping_l)
    for i in range(len(states)):
        state, tau_r, tau_l = states[i], torque[i, 0], torque[i, 1]
        k1 = _derivative_row(state, tau_r, tau_l, *terms)
        k2 = _derivative_row(state + 0.5 * h * k1, tau_r, tau_l, *terms)
        k3 = _derivative_row(state + 0.5 * h * k2, tau_r, tau_l, *terms)
        k4 = _derivative_row(state + h * k3, tau_r, tau_l, *terms)
        for j in range(5):  # element by element: the array expression's arithmetic, without its shape checks
            out[i, j] = state[j] + (h / 6.0) * (k1[j] + 2 * k2[j] + 2 * k3[j] + k4[j])
    return out


_BLOWN_UP = "the analytic state was not finite (NaN, infinite or beyond 1e10)"


class AnalyticPlant:
    """The Lagrange model as a plant: fixed-step RK4, torque held over each step.

    Args:
        params: the robot.
        timestep: integration step [s]; set it to the MuJoCo timestep to compare sample by sample.
        batch_size: number of robots simulated at once.
        coriolis: which Coriolis term, one of :data:`CORIOLIS_MODELS`.
        joint_terms: the wheel joints' damping, friction loss and torque range (the extended
            model); none, or ``WheelJointTerms()``, is the ideal model.
        scrub: the scrub of wide tyres, a dry friction on the yaw rate
            (:class:`~ddmr_mj.core.scrub.TyreScrub`); none is the point-contact model.
        castors: castors with friction (:class:`~ddmr_mj.core.castor.CastorDrag`); none is the
            frictionless castor of the paper's model.
        integrator: one of :data:`INTEGRATORS`: ``"rk4"`` (the default), or ``"mujoco"``, the
            same mechanics integrated as MuJoCo integrates them (:mod:`ddmr_mj.core.matched`;
            its Coriolis term is the derived one, which it does not take as a term).
        origin_offset: with ``integrator="mujoco"``, P's position (forward, left) [m] from the
            MuJoCo base body's origin, whose position MuJoCo moves along its velocity.
        rolling_radius: with ``integrator="mujoco"``, the radius [m] at which the tyres roll
            (default R): MuJoCo's contact point lies midway through the tyre's sink into the
            floor, so a tyre sunk by d rolls at R - d/2 (the gap budget's "contact sink").
        motor: a DC motor on each wheel (:class:`~ddmr_mj.core.motor.DCMotor`, quasi-static, as
            MuJoCo's ``dcmotor``): the plant's input is then each motor's voltage [V], not a
            torque; its back-EMF is a damping on the wheel, integrated with the joints' damping.
    """

    def __init__(
        self,
        params: RobotParams,
        *,
        timestep: float,
        batch_size: int = 1,
        coriolis: str = "derived",
        joint_terms: WheelJointTerms | None = None,
        scrub: TyreScrub | None = None,
        castors: tuple[CastorDrag, ...] | CastorDrag = (),
        integrator: str = "rk4",
        origin_offset: tuple[float, float] = (0.0, 0.0),
        rolling_radius: float | None = None,
        motor: DCMotor | None = None,
    ):
        if not isinstance(batch_size, int) or batch_size < 1:
            raise DdmrError(f"batch_size must be a positive integer, got {batch_size!r}")
        self.params = params
        self.timestep = check_timestep(timestep)
        self.batch_size = batch_size
        self.coriolis = CORIOLIS_MODELS.check(coriolis)
        self._choose_integrator(integrator, origin_offset, rolling_radius)
        self._velocity_heading = np.zeros(batch_size)  # [rad]: where the velocity rolls (integrator "mujoco")
        self.joint_terms = WheelJointTerms() if joint_terms is None else joint_terms
        present = self.joint_terms.present
        self._damping = np.array(self.joint_terms.damping) if "damping" in present else None
        if motor is not None and not isinstance(motor, DCMotor):
            raise DdmrError(f"motor takes a DCMotor, got {motor!r}")
        self.motor = motor
        self.input_kind = "torque" if motor is None else "voltage"  # what step() takes
        if motor is not None:  # the back-EMF's damping g^2 K^2 / R on each wheel, beside the joint's own
            self._damping = (np.zeros(2) if self._damping is None else self._damping) + motor.back_emf_damping
        self._clips = "torque_range" in present
        self.scrub = scrub
        self._set_up_friction(scrub, castors)
        self._rk4_terms = self._terms_of_rk4()
        self._state = np.zeros((batch_size, 5))
        self._wheel_angles = np.zeros((batch_size, 2))  # [rad] turned since the reset (sensor_readings)
        self._time = 0.0
        self.diverged_at = np.full(batch_size, np.nan)  # [s], NaN while the state stays finite
        self.diverged_reason: list[str | None] = [None] * batch_size

    def _set_up_friction(self, scrub: TyreScrub | None, castors) -> None:
        """The dry-friction rows in wheel space: each wheel joint's friction loss, the tyres' scrub
        on the yaw rate, and each castor's contact point (a disk of two rows); their limits, and
        the soft rows' impedance and damping rate (MuJoCo's soft friction, ``stuck_target``)."""
        params, terms = self.params, self.joint_terms
        present = terms.present
        rows, limits, soft = [], [], []
        impedance, damping_rate = [], []  # of each soft row (MuJoCo's soft friction, stuck_target)
        if "frictionloss" in present:
            rows += [(1.0, 0.0), (0.0, 1.0)]
            limits += list(terms.frictionloss)
            soft += [True, True]
            impedance += [terms.friction_impedance] * 2
            damping_rate += [terms.friction_damping_rate] * 2
        scrub_row = None
        if scrub is not None:
            scrub_row = len(rows)
            rows.append(tuple(params.forward_kinematics[1]))
            limits.append(scrub.moment)
            soft.append(scrub.soft)
            impedance.append(1.0)  # set below, from the row's Delassus
            damping_rate.append(scrub.damping_rate)
        castors = (castors,) if isinstance(castors, CastorDrag) else tuple(castors)
        if not all(isinstance(castor, CastorDrag) for castor in castors):
            raise DdmrError(f"castors takes CastorDrag objects, got {castors!r}")
        self.castors, self._disks = tuple(c for c in castors if c.drag > 0), []
        for castor in self.castors:
            self._disks.append((len(rows), len(rows) + 1))
            rows += [tuple(r) for r in castor.rows(params)]
            limits += [castor.drag, castor.drag]
            soft += [False, False]
            impedance += [1.0, 1.0]
            damping_rate += [0.0, 0.0]
        self._friction_rows = np.array(rows) if rows else None
        self._friction_limits, self._soft_rows = self.timestep * np.array(limits), np.array(soft)
        self._dry_friction = (
            DryFriction(params.inverse_wheel_space_inertia, self._friction_rows, self._disks) if rows else None
        )
        if "frictionloss" in present and 0 < terms.friction_impedance < 1 and terms.friction_inverse_weight > 0:
            # MuJoCo's friction-loss row: R = invweight (1 - d) / d, its regularised mass D = 1 / R,
            # against the row's own inverse inertia A: the impedance rho / (1 + rho), rho = D A
            mass = terms.friction_impedance / ((1 - terms.friction_impedance) * terms.friction_inverse_weight)
            for row in (0, 1):
                rho = mass * self._dry_friction.delassus[row, row]
                impedance[row] = rho / (1.0 + rho)
        if scrub_row is not None and scrub.soft:
            # MuJoCo's soft friction on the yaw: its force -D_s (a + b u) against the row's own
            # inverse inertia A gives the soft row's impedance rho / (1 + rho), rho = D_s A
            # (docs/derivation.md, "Scrub below its limit").
            rho = scrub.contact_inertia * self._dry_friction.delassus[scrub_row, scrub_row]
            impedance[scrub_row] = rho / (1.0 + rho)
        self._row_impedance, self._row_damping = np.array(impedance), np.array(damping_rate)
        # A pyramidal cone holds a sliding contact's friction to the hull of its edges: the scrub's
        # limit depends on the heading against the pyramid's axes (TyreScrub.limit_factor).
        self._pyramid_row = scrub_row if scrub is not None and scrub.pyramidal else None

    def _terms_of_rk4(self) -> tuple:
        """:func:`_rk4_rows`'s terms: kinematics, inverse inertia, Coriolis coefficient and form, damping."""
        params = self.params
        params_terms = (
            kernels.matrix_entries(params.forward_kinematics),
            kernels.matrix_entries(params.inverse_wheel_space_inertia),
        )
        coefficient = params.coriolis_coefficient if self.coriolis == "derived" else params.paper_coriolis_coefficient
        damping = (math.nan, math.nan) if self._damping is None else tuple(float(d) for d in self._damping)
        return params_terms + (float(coefficient), self.coriolis == "eq33") + damping

    def _choose_integrator(self, integrator: str, origin_offset, rolling_radius: float | None) -> None:
        """The integrator and, for MuJoCo's scheme, its terms (checked: one-line errors)."""
        params = self.params
        self.integrator = INTEGRATORS.check(integrator)
        if self.integrator == "mujoco" and self.coriolis != "derived":
            raise DdmrError(
                f"integrator 'mujoco' integrates the mechanics, whose Coriolis term is the derived one, not {self.coriolis!r}"
            )
        try:
            offset = tuple(float(v) for v in np.asarray(origin_offset, dtype=float).reshape(-1))
        except (TypeError, ValueError):
            offset = ()
        if len(offset) != 2 or not all(math.isfinite(v) for v in offset):
            raise DdmrError(f"origin_offset is (forward, left) [m], two finite numbers, got {origin_offset!r}")
        if offset != (0.0, 0.0) and self.integrator != "mujoco":
            raise DdmrError("origin_offset is a term of the matched plant (integrator 'mujoco')")
        self._matched_terms = matched_terms(params, offset)
        radius = params.wheel_radius if rolling_radius is None else rolling_radius
        if not (isinstance(radius, (int, float)) and 0 < radius <= params.wheel_radius):
            raise DdmrError(f"rolling_radius must be in (0, R = {params.wheel_radius:g}] m, got {rolling_radius!r}")
        if rolling_radius is not None and self.integrator != "mujoco":
            raise DdmrError("rolling_radius is a term of the matched plant (integrator 'mujoco')")
        half_track = params.half_track
        self._rolling = (radius / 2, radius / 2, radius / (2 * half_track), -radius / (2 * half_track))

    @property
    def time(self) -> float:
        """Simulated time [s]."""
        return self._time

    @property
    def pose(self) -> np.ndarray:
        """(x [m], y [m], theta [rad]) of P, shape (batch, 3)."""
        return self._state[:, :3].copy()

    @property
    def wheel_speeds(self) -> np.ndarray:
        """(right, left) wheel speeds [rad/s], shape (batch, 2)."""
        return self._state[:, 3:].copy()

    def sensor_readings(self) -> tuple[np.ndarray, np.ndarray]:
        """(wheel angles (batch, 2) [rad] turned since the reset, by the trapezoid of each step's
        speeds; the yaw rate (batch,) [rad/s] of the state): what the encoders and the gyro read."""
        yaw_rate = self._state[:, 3:] @ self.params.forward_kinematics[1]
        return self._wheel_angles.copy(), yaw_rate

    def reset(self, pose, wheel_speeds=None) -> None:
        """Start every robot of the batch at ``pose`` (batch, 3) with ``wheel_speeds`` (batch, 2)."""
        self._state[:, :3] = as_batch(pose, self.batch_size, 3, "pose")
        self._state[:, 3:] = as_batch(
            np.zeros(2) if wheel_speeds is None else wheel_speeds, self.batch_size, 2, "wheel_speeds"
        )
        self._velocity_heading[:] = self._state[:, 2]
        self._wheel_angles[:] = 0.0
        self._time = 0.0
        self.diverged_at[:] = np.nan
        self.diverged_reason = [None] * self.batch_size

    def step(self, wheel_torque, disturbance_torque=None) -> None:
        """Advance one timestep under wheel torque plus disturbance [N m], each (batch, 2); with a
        :attr:`motor`, ``wheel_torque`` is each motor's voltage [V].

        The torque is first limited to the actuators' range (extended model). Dry friction is
        resolved as an impulse over the step (:meth:`~ddmr_mj.core.friction.DryFriction.impulse`)
        from the speeds the step would reach without it, then applied as a constant torque during
        a second pass, so that a wheel held by friction stays at rest within the step.
        """
        torque, bad_torque = torque_input(wheel_torque, self.diverged_at, "wheel_torque")
        if self.motor is not None:
            # The motor's torque at the step's speeds, less the back-EMF damping the integration
            # applies (implicitly, as MuJoCo's implicitfast does): what is left is g K V / R where
            # the motor is within its saturation.
            speeds = self._state[:, 3:]
            torque = self.motor.wheel_torque(torque, speeds) + self.motor.back_emf_damping * speeds
        if self._clips:
            torque = self.joint_terms.clip_torque(torque)
        if disturbance_torque is not None:
            torque = torque + as_batch(disturbance_torque, self.batch_size, 2, "disturbance_torque")
        with np.errstate(over="ignore", invalid="ignore"):  # a diverging run becomes NaN, flagged below
            state, heading = self._advance(self._state, torque)
            if self._friction_rows is not None:
                impulse = self._friction(self._state[:, 3:], state[:, 3:])
                state, heading = self._advance(self._state, torque - impulse / self.timestep)
        # the wheels' angles by the trapezoid of the step's speeds (no sensor reads between steps)
        self._wheel_angles += 0.5 * self.timestep * (self._state[:, 3:] + state[:, 3:])
        self._state, self._velocity_heading = state, heading
        self._time += self.timestep
        if bad_torque is not None:
            mark_diverged(self.diverged_at, self.diverged_reason, bad_torque, self._time, BAD_TORQUE)
        if not np.abs(self._state).max() <= MAX_VALUE:  # NaN fails <= too; the common case checks once
            blown = ~np.all(np.abs(self._state) <= MAX_VALUE, axis=1)
            mark_diverged(self.diverged_at, self.diverged_reason, blown, self._time, _BLOWN_UP)
        self._state[~np.isnan(self.diverged_at)] = np.nan

    def _friction(self, start_speeds: np.ndarray, free_speeds: np.ndarray) -> np.ndarray:
        """Wheel-space friction impulse of the step [N m s], (batch, 2), from every dry-friction row."""
        rows = self._friction_rows
        start, free = start_speeds @ rows.T, free_speeds @ rows.T
        soft = stuck_target(start, free, self._row_impedance, self._row_damping, self.timestep)
        target = np.where(self._soft_rows, soft, 0.0)
        limits = self._friction_limits
        if self._pyramid_row is not None:
            limits = np.repeat(limits[None], len(start_speeds), axis=0)
            limits[:, self._pyramid_row] *= self.scrub.limit_factor(self._state[:, 2])
        return self._dry_friction.impulse(free_speeds, limits, target) @ rows

    def _advance(self, state: np.ndarray, torque: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(state, heading at which its velocity rolls) after one step of every robot: RK4 of
        :func:`_derivative_row` (compiled: :func:`_rk4_rows`) or MuJoCo's scheme
        (:func:`~ddmr_mj.core.matched.matched_rows`)."""
        torque = np.ascontiguousarray(np.broadcast_to(torque, (len(state), 2)), dtype=float)
        if self.integrator == "rk4":
            return _rk4_rows(state, torque, self.timestep, *self._rk4_terms), state[:, 2]
        _, _, _, _, damping_r, damping_l = self._rk4_terms
        return matched_rows(
            state,
            self._velocity_heading,
            torque,
            self.timestep,
            self._rolling,
            self._matched_terms,
            damping_r,
            damping_l,
        )
