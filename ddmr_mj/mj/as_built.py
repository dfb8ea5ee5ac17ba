"""A robot as built: the profile beside its MJCF file (``as_built.json``), each number with its source.

The profile holds what the robot file does not: the drive and the loop. Its sections:

* ``motor``: the DC motor of each wheel (:class:`~ddmr_mj.core.motor.DCMotor`, from the datasheet's
  nominal voltage, stall torque and no-load speed at the wheel, the supply and a torque
  saturation), which ``--realism as-built`` puts on the wheels as MuJoCo's ``dcmotor`` and into
  the analytic plant;
* ``control``: the loop's rate [Hz] and its delay [s];
* ``encoders``: counts per wheel revolution;
* ``imu``: the gyro's noise density, turn-on bias and bias walk;
* ``tyres`` (optional): the floor contact of tyres and castor as built, MuJoCo's ``solref`` and
  ``solimp``, where the robot file's contact is not the real tyre's (the TurtleBot's rigid
  cylinders glide off the floor as they scrub, ``docs/as-built.md``); none: the file's.

Every number carries a ``sources`` entry in its section: a datasheet, or, where nothing is
published, the assumption made.
"""

from __future__ import annotations

import dataclasses
import json
import math
import pathlib

from ddmr_mj.core.digital import DigitalDrive
from ddmr_mj.core.errors import DdmrError
from ddmr_mj.core.motor import DCMotor
from ddmr_mj.core.realism import RealismConfig, drive_of
from ddmr_mj.mj.settings import ModelSettings

PROFILE_FILE = "as_built.json"
_CONTROL_FIELDS = ("rate_Hz", "delay_s")
_ENCODER_FIELDS = ("ticks_per_revolution",)
_IMU_FIELDS = ("gyro_noise_density_rad_s_sqrtHz", "gyro_bias_rad_s", "gyro_bias_walk_rad_s_sqrts")
_MOTOR_FIELDS = (
    "nominal_voltage_V",
    "stall_torque_Nm",
    "no_load_speed_rad_s",
    "gear",
    "supply_voltage_V",
    "torque_saturation_Nm",
)


@dataclasses.dataclass(frozen=True)
class AsBuilt:
    """A robot's as-built profile.

    Attributes:
        path: the profile's file.
        robot: the robot it describes (the profile's own name for it).
        motor: each wheel's DC motor.
        sources: where each motor number comes from, by field.
        control_rate: the loop's rate [Hz]; delay: its delay [s].
        encoder_ticks: counts per wheel revolution.
        gyro: (noise density [rad/s/sqrt(Hz)], turn-on bias [rad/s], bias walk [rad/s/sqrt(s)]).
        loop_sources: where each number of the control, encoder, imu and tyres sections comes
            from, by ``section.field``.
        tyre_contact: (solref, solimp) of tyres and castor as built; none: the robot file's.
    """

    path: pathlib.Path
    robot: str
    motor: DCMotor
    sources: dict
    control_rate: float
    delay: float
    encoder_ticks: int
    gyro: tuple[float, float, float]
    loop_sources: dict
    tyre_contact: tuple[tuple[float, ...], tuple[float, ...]] | None = None

    def describe(self) -> list[str]:
        """One line per number with its source, for the reports."""
        lines = [f"{field}: {self.sources[field]}" for field in _MOTOR_FIELDS]
        return lines + [f"{field}: {source}" for field, source in self.loop_sources.items()]


def profile_path(model_path: str | pathlib.Path) -> pathlib.Path:
    """Where the as-built profile of the robot whose MJCF file is ``model_path`` lies (its folder)."""
    return pathlib.Path(model_path).resolve().parent / PROFILE_FILE


def load_as_built(model_path: str | pathlib.Path) -> AsBuilt:
    """The as-built profile beside the robot file ``model_path``.

    Raises:
        DdmrError: there is none, it is not JSON, a motor number is missing, not a number or out of
            range, or a number has no source; one line each.
    """
    path = profile_path(model_path)
    if not path.is_file():
        raise DdmrError(
            f"--realism as-built needs the robot's drive: no {PROFILE_FILE} beside {pathlib.Path(model_path)}"
            f" (see models/turtlebot3_burger/{PROFILE_FILE})"
        )
    try:
        data = json.loads(path.read_text())
    except (OSError, ValueError) as error:
        raise DdmrError(f"{path} is not a JSON profile: {' '.join(str(error).split())}") from None
    if not isinstance(data, dict):
        raise DdmrError(f"{path} has no 'motor' section")
    # the motor's numbers are checked as numbers here, their ranges by DCMotor (its own one lines)
    values, sources = _section(path, data, "motor", _MOTOR_FIELDS, ranged=False, none_is_inf=("torque_saturation_Nm",))
    loop_values, loop_sources = {}, {}
    for section, fields in (("control", _CONTROL_FIELDS), ("encoders", _ENCODER_FIELDS), ("imu", _IMU_FIELDS)):
        numbers, sources_of = _section(path, data, section, fields)
        loop_values.update(numbers)
        loop_sources.update({f"{section}.{field}": text for field, text in sources_of.items()})
    tyre_contact = _tyres(path, data, loop_sources)
    ticks = loop_values["ticks_per_revolution"]
    if ticks != int(ticks):
        raise DdmrError(f"{path}: encoders field 'ticks_per_revolution' must be a whole number, got {ticks:g}")
    dc_motor = DCMotor.from_nominal(
        values["nominal_voltage_V"],
        values["stall_torque_Nm"],
        values["no_load_speed_rad_s"],
        gear=values["gear"],
        supply_voltage=values["supply_voltage_V"],
        torque_saturation=values["torque_saturation_Nm"],
    )
    return AsBuilt(
        path=path, robot=str(data.get("robot", "")), motor=dc_motor, sources=dict(data["motor"]["sources"]),
        control_rate=loop_values["rate_Hz"], delay=loop_values["delay_s"], encoder_ticks=int(ticks),
        gyro=tuple(loop_values[field] for field in _IMU_FIELDS), loop_sources=loop_sources,
        tyre_contact=tyre_contact,
    )  # fmt: skip


def _tyres(path: pathlib.Path, data: dict, loop_sources: dict):
    """(solref, solimp) of the profile's optional ``tyres`` section, none without one; their
    sources go into ``loop_sources``. One-line errors: solref a time constant and damping ratio
    (both > 0) or MuJoCo's direct stiffness and damping (both <= 0), solimp 0 < dmin <= dmax < 1 and
    a width > 0 (MuJoCo's compiler takes any numbers)."""
    part = data.get("tyres")
    if part is None:
        return None
    if not isinstance(part, dict):
        raise DdmrError(f"{path}: its tyres must be a section with solref, solimp and sources, got {part!r}")
    sources = part.get("sources")
    if not isinstance(sources, dict):
        raise DdmrError(f"{path}: its tyres have no 'sources' (each number says where it comes from)")
    contact = []
    for field, size in (("solref", 2), ("solimp", 3)):
        value = part.get(field)
        if not isinstance(sources.get(field), str) or not sources[field].strip():
            raise DdmrError(f"{path}: tyres field {field!r} has no source")
        numbers = value if isinstance(value, list) and len(value) == size else []
        if not numbers or not all(
            isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v) for v in numbers
        ):
            raise DdmrError(f"{path}: tyres field {field!r} must be {size} finite numbers, got {value!r}")
        contact.append(tuple(float(v) for v in numbers))
        loop_sources[f"tyres.{field}"] = sources[field]
    (first, second), (dmin, dmax, width) = contact
    if not ((first > 0 and second > 0) or (first <= 0 and second <= 0)):
        raise DdmrError(f"{path}: tyres solref takes a time constant and damping ratio > 0 or a stiffness and damping <= 0, got {list(contact[0])}")  # fmt: skip
    if not (0 < dmin <= dmax < 1 and width > 0):
        raise DdmrError(f"{path}: tyres solimp takes 0 < dmin <= dmax < 1 and a width > 0, got {list(contact[1])}")
    return contact[0], contact[1]


def _section(path: pathlib.Path, data: dict, section: str, fields: tuple[str, ...], *, ranged: bool = True,
             none_is_inf: tuple[str, ...] = ()) -> tuple[dict, dict]:  # fmt: skip
    """({field: number}, {field: source}) of the profile's ``section``: every field a number (where
    ``ranged``, finite and >= 0, a rate and a count > 0; a field of ``none_is_inf`` may be null:
    none, inf), each with its source; one-line errors."""
    part = data.get(section)
    if not isinstance(part, dict):
        raise DdmrError(f"{path} has no {section!r} section (see models/turtlebot3_burger/{PROFILE_FILE})")
    sources = part.get("sources")
    if not isinstance(sources, dict):
        raise DdmrError(f"{path}: its {section} has no 'sources' (each number says where it comes from)")
    values = {}
    for field in fields:
        if field not in part:
            raise DdmrError(f"{path}: {section} field {field!r} is missing")
        if not isinstance(sources.get(field), str) or not sources[field].strip():
            raise DdmrError(f"{path}: {section} field {field!r} has no source")
        value = math.inf if part[field] is None and field in none_is_inf else part[field]
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise DdmrError(f"{path}: {section} field {field!r} must be a number, got {value!r}")
        if ranged and not 0 <= value < math.inf:
            raise DdmrError(f"{path}: {section} field {field!r} must be a finite number >= 0, got {value!r}")
        if field in ("rate_Hz", "ticks_per_revolution") and value == 0:
            raise DdmrError(f"{path}: {section} field {field!r} must be positive, got {value!r}")
        values[field] = float(value)
    return values, {field: sources[field] for field in fields}


def loop_as_built(realism: RealismConfig, model_path: str | pathlib.Path, seed: int = 0):
    """(the robot's loop as ``realism`` asks for it, a :class:`~ddmr_mj.core.digital.DigitalDrive`
    or none for the ideal loop; the profile it read, or none)."""
    profile = load_as_built(model_path) if realism.needs_profile else None
    return drive_of(realism, profile, seed), profile


def settings_for_drive(settings: ModelSettings, drive: DigitalDrive | None) -> ModelSettings:
    """``settings`` with what ``drive`` needs of the MuJoCo robot: its encoders and gyro where it
    senses, its DC motor where it has one (in place of the file's torque motor and its limit), its
    tyres' contact as built where the profile gives one."""
    if drive is None:
        return settings
    motor = {"dc_motor": drive.motor, "torque_limit": None} if drive.motor is not None else {}
    return tyres_as_built(dataclasses.replace(settings, imu_sensors=drive.senses, **motor), drive.tyre_contact)


def tyres_as_built(settings: ModelSettings, tyre_contact: tuple[tuple[float, ...], tuple[float, ...]] | None) -> ModelSettings:  # fmt: skip
    """``settings`` with the floor contact (solref, solimp) ``tyre_contact`` of tyres and castor
    (none: as they are); a contact ``settings`` sets itself (a sweep's ``--contact.solref`` and
    ``--contact.solimp``) wins over the profile's."""
    if tyre_contact is None:
        return settings
    solref, solimp = tyre_contact
    return dataclasses.replace(
        settings,
        solref=solref if settings.solref is None else settings.solref,
        solimp=solimp if settings.solimp is None else settings.solimp,
    )
