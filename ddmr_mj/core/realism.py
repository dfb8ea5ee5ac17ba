"""``--realism ideal|as-built|lab``: the configuration of the robot's loop as built, and the drive it gives.

* ``ideal`` (the default): the controller reads the true state at every physics step and drives
  ideal torque sources; today's numbers, bit for bit.
* ``as-built``: the robot's profile (``models/<robot>/as_built.json``, :mod:`ddmr_mj.mj.as_built`):
  its loop rate and delay, its encoders and gyro read by its own firmware's estimate
  (``gyro-odometry``: the distance from the encoders, the heading from the gyro, as the
  TurtleBot3's firmware does), and its DC motor on each wheel.
* ``lab``: ``as-built`` plus a motion-capture pose (:data:`LAB_POSE`) fused by an EKF.

Every item has its own flag, which overrides the level's value (``--control-rate``, ``--delay``,
``--estimator``, ``--encoder-ticks``, ``--gyro-noise-scale``, ``--drive``, ``--back-emf``,
``--tyre-contact``, the external pose's rate, noise and latency). ``--predict`` adds what no level
has: a predictor for the delay. Pure Python: the profile is read by the caller and handed in.
"""

from __future__ import annotations

import dataclasses
import math

from ddmr_mj.core.digital import BACK_EMF, TRUTH, DigitalDrive
from ddmr_mj.core.errors import DdmrError
from ddmr_mj.core.estimation import ESTIMATORS
from ddmr_mj.core.schema import setting
from ddmr_mj.core.sensing import SensorSpec

REALISMS = ("ideal", "as-built", "lab")
DRIVES = ("torque", "dcmotor")
# The tyres' floor contact as built: the profile's (where it gives one), or the robot file's.
TYRE_CONTACTS = ("profile", "file")
# The lab's motion capture: 50 Hz, 5 mm on x and y, 20 ms late (the issue's); its heading noise is
# ours: 0.02 rad, two markers 35 cm apart each seen to 5 mm.
LAB_POSE = {"pose_rate": 50.0, "pose_sigma": 0.005, "pose_heading_sigma": 0.02, "pose_latency": 0.02}
# The bar of the robot as built: within 2 cm and 0.02 rad of the reference, on the true pose.
AS_BUILT_TOLERANCE = {"position_tolerance": 0.02, "heading_tolerance": 0.02}
_ESTIMATOR_OF = {"ideal": TRUTH, "as-built": "gyro-odometry", "lab": "ekf"}


@dataclasses.dataclass(frozen=True)
class RealismConfig:
    """How real the robot's loop is (``--realism``), each item overridable by its own flag."""

    level: str = setting(
        "ideal",
        "ideal (the true state every physics step, ideal torque), as-built (the robot's as_built.json: loop rate,"
        " delay, encoders, gyro, DC motor) or lab (as-built plus a motion-capture pose fused by an EKF)",
        flag="--realism",
    )
    control_rate: float | None = setting(
        None, "the controller's rate [Hz]; none: the profile's (as-built, lab), every physics step (ideal)",
        flag="--control-rate",
    )  # fmt: skip
    delay: float | None = setting(
        None, "from a measurement to the torque it gives [s]; none: the profile's (as-built, lab), 0 (ideal)",
        flag="--delay",
    )  # fmt: skip
    estimator: str | None = setting(
        None,
        f"what the controller sees: {', '.join((TRUTH, *ESTIMATORS))}; none: truth (ideal), gyro-odometry"
        " (as-built), ekf (lab)",
        flag="--estimator",
    )
    encoder_ticks: int | None = setting(
        None, "encoder counts per wheel revolution; none: the profile's (exact where there is none)",
        flag="--encoder-ticks",
    )  # fmt: skip
    gyro_noise_scale: float = setting(
        1.0, "factor on the profile's gyro noise density, bias and bias walk", flag="--gyro-noise-scale"
    )
    drive: str | None = setting(
        None, "the wheels' drive: torque, or dcmotor (the profile's); none: torque (ideal), dcmotor (as-built, lab)",
        flag="--drive",
    )  # fmt: skip
    supply_voltage: float | None = setting(None, "the DC motor's supply [V]; none: the profile's")
    back_emf: str | None = setting(
        None, "where the DC motor's voltage compensates its back-EMF: reference (the controller's wheel-speed"
        " reference, the measured speed where it gives none) or measured; none: reference",
        flag="--back-emf",
    )  # fmt: skip
    tyre_contact: str | None = setting(
        None, "the floor contact of tyres and castor: profile (the as_built.json's tyres, where it gives them)"
        " or file (the robot file's); none: profile (as-built, lab)",
        flag="--tyre-contact",
    )  # fmt: skip
    pose_rate: float | None = setting(None, "the external pose's rate [Hz]; none: 50 (lab), no external pose (else)")
    pose_sigma: float | None = setting(None, "its noise on x and y [m]; none: 0.005 (lab)")
    pose_heading_sigma: float | None = setting(None, "its noise on the heading [rad]; none: 0.02 (lab, ours)")
    pose_latency: float | None = setting(None, "its latency [s]; none: 0.02 (lab)")
    predict: bool = setting(
        False, "the controller acts on its estimate carried forward by the delay, against the reference of"
        " the moment its output lands (a predictor for the known delay; not the robots' firmware's)",
        flag="--predict",
    )  # fmt: skip

    def __post_init__(self):
        if self.level not in REALISMS:
            raise DdmrError(f"unknown realism {self.level!r}; choose one of {', '.join(REALISMS)}")
        if self.estimator is not None and self.estimator not in (TRUTH, *ESTIMATORS):
            raise DdmrError(f"unknown estimator {self.estimator!r}; choose one of {', '.join((TRUTH, *ESTIMATORS))}")
        if self.drive is not None and self.drive not in DRIVES:
            raise DdmrError(f"unknown drive {self.drive!r}; choose one of {', '.join(DRIVES)}")
        if self.back_emf is not None and self.back_emf not in BACK_EMF:
            raise DdmrError(f"unknown back-EMF compensation {self.back_emf!r}; choose one of {', '.join(BACK_EMF)}")
        check_tyre_contact(self.tyre_contact, self.level)
        for name in ("control_rate", "supply_voltage", "pose_rate"):
            value = getattr(self, name)
            if value is not None and not (0 < value < math.inf):
                raise DdmrError(f"{name.replace('_', ' ')} must be a positive finite number, got {value}")
        for name in ("delay", "pose_sigma", "pose_heading_sigma", "pose_latency"):
            value = getattr(self, name)
            if value is not None and not (0 <= value < math.inf):
                raise DdmrError(f"{name.replace('_', ' ')} must be a finite number >= 0, got {value}")
        if not (0 <= self.gyro_noise_scale < math.inf):
            raise DdmrError(f"gyro noise scale must be a finite number >= 0, got {self.gyro_noise_scale}")
        if not isinstance(self.predict, bool):
            raise DdmrError(f"predict takes true or false, got {self.predict!r}")
        if self.encoder_ticks is not None and self.encoder_ticks < 1:
            raise DdmrError(f"encoder ticks must be a positive whole number, got {self.encoder_ticks}")

    @property
    def needs_profile(self) -> bool:
        """Whether the drive takes numbers from the robot's ``as_built.json``."""
        return self.level != "ideal" or self.drive == "dcmotor"

    @property
    def wants_motor(self) -> bool:
        return (self.drive or ("torque" if self.level == "ideal" else "dcmotor")) == "dcmotor"


def check_tyre_contact(choice: str | None, level: str) -> None:
    """One-line errors of ``--tyre-contact``: a choice not in :data:`TYRE_CONTACTS`, or one given
    at ``level`` ideal, which takes nothing of the profile but its motor."""
    if choice is not None and choice not in TYRE_CONTACTS:
        raise DdmrError(f"unknown tyre contact {choice!r}; choose one of {', '.join(TYRE_CONTACTS)}")
    if choice is not None and level == "ideal":
        raise DdmrError("--tyre-contact picks the profile's tyres or the file's: it takes --realism as-built or lab")


def drive_of(config: RealismConfig, profile=None, seed: int = 0) -> DigitalDrive | None:
    """The loop ``config`` asks for, with the numbers of the robot's ``profile`` (an
    :class:`~ddmr_mj.mj.as_built.AsBuilt`; needed where :attr:`RealismConfig.needs_profile`), its
    sensors seeded by ``seed``; none where it is the ideal loop (the ideal path runs, bit for bit)."""
    if config.needs_profile and profile is None:
        raise DdmrError(f"--realism {config.level} needs the robot's as_built.json profile")
    _refuse_unused(config, config.estimator or _ESTIMATOR_OF[config.level])
    level, lab = config.level, config.level == "lab"
    built = profile if level != "ideal" else None  # the ideal loop takes no number of the profile but its motor
    rate = config.control_rate if config.control_rate is not None else (built.control_rate if built else None)
    delay = config.delay if config.delay is not None else (built.delay if built else 0.0)
    ticks = config.encoder_ticks if config.encoder_ticks is not None else (built.encoder_ticks if built else None)
    density, bias, walk = (config.gyro_noise_scale * g for g in built.gyro) if built else (0.0, 0.0, 0.0)
    pose = {name: getattr(config, name) for name in LAB_POSE}
    pose = {name: (LAB_POSE[name] if lab else None) if value is None else value for name, value in pose.items()}
    sensors = SensorSpec(
        encoder_ticks=ticks, gyro_noise_density=density, gyro_bias=bias, gyro_bias_walk=walk,
        pose_rate=pose["pose_rate"], pose_sigma=pose["pose_sigma"] or 0.0,
        pose_heading_sigma=pose["pose_heading_sigma"] or 0.0, pose_latency=pose["pose_latency"] or 0.0,
    )  # fmt: skip
    motor = None
    if config.wants_motor:
        motor = profile.motor
        if config.supply_voltage is not None:
            motor = dataclasses.replace(motor, supply_voltage=float(config.supply_voltage))
    estimator = config.estimator or _ESTIMATOR_OF[level]
    tyres = built.tyre_contact if built and (config.tyre_contact or "profile") == "profile" else None
    drive = DigitalDrive(
        control_period=None if rate is None else 1.0 / rate, delay=float(delay), sensors=sensors,
        estimator=estimator, motor=motor, seed=seed, predict=config.predict, back_emf=config.back_emf or "reference",
        tyre_contact=tyres,
    )  # fmt: skip
    return None if drive.ideal else drive


def _refuse_unused(config: RealismConfig, estimator: str) -> None:
    """A flag whose item the loop would not use is a one-line error, never silently dropped."""
    if config.back_emf is not None and not config.wants_motor:
        raise DdmrError("--back-emf is where a DC motor's voltage compensates its back-EMF: it takes --drive dcmotor")
    if config.level == "ideal" and config.gyro_noise_scale != 1.0:
        raise DdmrError("--gyro-noise-scale scales the profile's gyro: it takes --realism as-built or lab")
    given_pose = [name for name in LAB_POSE if getattr(config, name) is not None]
    if estimator == TRUTH and (config.encoder_ticks is not None or config.gyro_noise_scale != 1.0 or given_pose):
        raise DdmrError("--estimator truth: the controller sees the true state, and the sensors' flags would go unused")
    if estimator != "ekf" and given_pose:
        raise DdmrError(f"only the ekf fuses an external pose: --realism.{given_pose[0].replace('_', '-')} takes --estimator ekf")  # fmt: skip


def describe_drive(drive: DigitalDrive, profile=None) -> dict:
    """The loop as run, for the reports: rate, delay, sensors, estimator, motor, and the profile's sources."""
    sensors = dataclasses.asdict(drive.sensors)
    return {
        "control_period_s": drive.control_period,
        "control_rate_Hz": None if drive.control_period is None else 1.0 / drive.control_period,
        "delay_s": drive.delay,
        "predict": drive.predict,
        "estimator": drive.estimator,
        "sensors": sensors if drive.senses else None,
        "motor": None
        if drive.motor is None
        else {**dataclasses.asdict(drive.motor), "describe": drive.motor.describe()},
        "back_emf": None if drive.motor is None else drive.back_emf,
        "tyre_contact": None
        if drive.tyre_contact is None
        else {"solref": list(drive.tyre_contact[0]), "solimp": list(drive.tyre_contact[1])},
        "seed": drive.seed,
        "profile": None if profile is None else str(profile.path),
        "sources": None if profile is None else profile.describe(),
    }
