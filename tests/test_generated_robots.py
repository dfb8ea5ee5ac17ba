"""Robot files nobody here wrote: differential drives generated at random through ``MjSpec``.

Property-based (hypothesis): :func:`designs` draws physical robots in every form a robot file
may take (COM ahead of or behind the axle, castors in front, behind or both, sphere or cylinder
tyres, torque motors, velocity or position servos, a tendon drive or no actuators, the chassis
and wheels split over several bodies, any frames and names, exact or 6-digit numbers);
:mod:`robot_generator` (test support, ``tests/robot_generator.py``) writes each one, and the tests check that ``load_robot`` takes it,
reads back the parameters it was built with, ends with one torque motor per wheel and, for
point-contact tyres, that the open-loop validation meets the 0.5 % bar. Broken robots (every
one of :data:`robot_generator.DEFECTS`) must each get their own one-line ``DdmrError``.

The number of examples comes from the hypothesis profile (``tests/conftest.py``): ``ci`` by
default (the same examples every run, about 20 s), ``campaign`` for a long random run (10 600
robots, 600 of them validated, about 20 minutes on one core)::

    pytest tests/test_generated_robots.py -p no:cacheprovider --hypothesis-profile campaign

Domain (SI units; "log": log-uniform). Every robot: wheel radius R 0.02-0.25 m (log); half track
L 1.5-10 R; chassis mass m_c 0.3-150 kg (log); wheel mass m_w 1-40 % of m_c (log);
I_w 0.25-1 m_w R^2; I_m 0.51-30 I_w (log; Table 1 has 26.7); I_c = m_c (k L)^2, k 0.2-1.5;
armature 0 or 1-500 % of I_w; roll and pitch moments 0.1-2 times the yaw one, principal axes
turned at random; castors (one on the centre line or a pair at +-0.2-0.8 L, radius 0.2-1 R) at
0.4-2 L from the axle and at least 1.1 (R + castor radius), in front, behind or both, the
chassis COM 0-90 % of the way from the axle to them; COM height -0.5 R to L above the axle; tyre
friction 0.5-1.5; cylinder tyres 0.2-1.2 R wide.

The validated robots (``validated=True``) stay where the comparison's premises hold, and why:

* castors on one side only (one, or a pair side by side), the COM 5-30 % of the way to them: the
  default torque (``default_torque_scale``) assumes the tyres carry the whole weight, and the
  nearer the castor, the more it takes off them; with castors in front and behind the load split
  is statically indeterminate and MuJoCo's soft contacts give the castors much of it (measured:
  a 20 kg robot with castor pairs at +-0.15 m slips 3 m/s, gaps 7-15 %); with the COM over the
  axle the default torque is 0 N m (the xfail test below);
* tyre friction 1-1.5: the default torque is a third of what mu = 1 carries;
* m_w >= 3 % of m_c and (I_w + armature) >= 0.015 m R^2 (TurtleBot3 0.019, Pioneer 0.045): a
  lighter wheel spins up within a physics step under the torque step and slips on MuJoCo's soft
  contact (measured: 0.04 m/s slip, gaps 1-4 %);
* L >= 0.08 m (TurtleBot3-sized and up): smaller, faster robots creep laterally on the soft
  contact in the turning profile (gaps 1-2.3 % at L = 3-7 cm, falling as the same robot is
  scaled up);
* the analytic model's own trajectories use at most half the tyre grip sideways, peak v omega
  <= mu g / 2 (``_grip_used``, checked before MuJoCo runs): the analytic model rolls whatever
  the friction, MuJoCo's tyres slide beyond it (measured: a 0.67 kg robot at peak v omega =
  1.02 g, mu = 1, slid at 1.45 m/s, gap 0.71 %; with mu = 1.5, 0.15 %).

The bar is checked over 2 s profiles (``DURATION``; the shipped robots' test uses 5 s, by
whose end a robot on 2-3 cm wheels drives at 10-15 m/s). Over 5 s, with the same domain and grip
check, 4 of 106 distinct robots missed it, all one family (R = 0.20 m, L = 1.7 R): turning
profile 0.60-0.67 %.
"""

from __future__ import annotations

import dataclasses
import math
import re
import tempfile
from pathlib import Path

import mujoco
import numpy as np
import pytest
import robot_generator as generated  # test support beside this file (tests/ is on sys.path)
from hypothesis import assume, given, note, settings
from hypothesis import strategies as st
from robot_generator import DEFECTS, DiffDriveDesign, RobotNames

from ddmr_mj.core.analytic import AnalyticPlant
from ddmr_mj.core.errors import DdmrError
from ddmr_mj.core.open_loop import PROFILES, default_torque_scale, run_open_loop
from ddmr_mj.mj.adapter import actuated_joints
from ddmr_mj.mj.loading import load_robot
from ddmr_mj.studies.validation import MATCHED, castor_first, validate

BAR = 0.005  # the documented open-loop bar for point-contact tyres (models/*/README.md)
MATCHED_BAR = 0.001  # and with the matched plant (the headline): 0.1 % of path (issue 20)
DURATION = 2.0  # [s] of each validation profile (the shipped robots' bar is checked over 5 s)


def _examples(share: float, least: int = 1) -> int:
    """Examples for one property: ``share`` of the loaded profile's ``max_examples``."""
    return max(least, round(settings.default.max_examples * share))


# --- strategies -----------------------------------------------------------------------------------


def _uniform(low: float, high: float):
    return st.floats(low, high, allow_nan=False, allow_infinity=False)


def _log_uniform(low: float, high: float):
    return st.floats(math.log(low), math.log(high)).map(math.exp)


# no underscore: the names made from them with a suffix ("_link", "_1", "_mount") cannot meet
_IDENTIFIER = st.from_regex(r"[a-z][a-z0-9]{0,10}", fullmatch=True)
_CONVENTIONS = (  # (right, left) wheel joint names found in robot files
    ("right_wheel", "left_wheel"),
    ("wheel_right_joint", "wheel_left_joint"),
    ("joint_right_wheel", "joint_left_wheel"),
    ("right_wheel_hinge", "left_wheel_hinge"),
    ("rw", "lw"),
)


@st.composite
def robot_names(draw) -> RobotNames:
    """Names as robot files have them: a known convention or random identifiers, some elements unnamed."""
    words = draw(st.lists(_IDENTIFIER, min_size=12, max_size=12, unique=True))
    if draw(st.booleans()):
        right, left = draw(st.sampled_from(_CONVENTIONS))
        words = [w for w in words if w not in (right, left)][:10] + [right, left]
    blank = lambda word: draw(st.sampled_from((word, word, word, "")))  # noqa: E731
    right_actuator, left_actuator = f"{words[10]}_act", f"{words[11]}_act"
    if draw(st.integers(0, 3)) == 0:  # named like the motor the loader adds to the other wheel
        right_actuator = f"{words[11]}_torque"
    return RobotNames(
        model=words[0],
        base=blank(words[1]),
        base_joint=blank(words[2]),
        right_wheel=words[10],
        left_wheel=words[11],
        right_body=blank(f"{words[3]}_link"),
        left_body=blank(f"{words[4]}_link"),
        right_tyre=blank(words[3]),
        left_tyre=blank(words[4]),
        right_actuator=right_actuator,
        left_actuator=left_actuator,
        payload=words[5],
        castor=draw(st.sampled_from((words[6], words[6], "", "ddmr_floor"))),  # the loader's floor's name, too
        forward_tendon=f"{words[7]}_fwd",
        turn_tendon=f"{words[8]}_turn",
        floor=words[9],
    )


@st.composite
def _unit_quaternion(draw):
    kind = draw(st.sampled_from(("identity", "yaw", "any")))
    if kind == "identity":
        return (1.0, 0.0, 0.0, 0.0)
    if kind == "yaw":
        angle = draw(_uniform(-math.pi, math.pi))
        return (math.cos(angle / 2), 0.0, 0.0, math.sin(angle / 2))
    vector = np.array(draw(st.lists(_uniform(-1, 1), min_size=4, max_size=4)))
    assume(np.linalg.norm(vector) > 0.1)
    return tuple((vector / np.linalg.norm(vector)).tolist())


@st.composite
def designs(draw, tyre: str | None = None, *, validated: bool = False) -> DiffDriveDesign:
    """A physical differential-drive robot over the module's domain (``tyre`` fixes the tyre shape).

    ``validated`` narrows it to where the open-loop validation's assumptions hold (module docstring).
    """
    radius = draw(_log_uniform(0.02, 0.25))
    half_track = radius * draw(_uniform(1.5, 10.0))
    chassis_mass = draw(_log_uniform(0.3, 150.0))
    wheel_mass = chassis_mass * draw(_log_uniform(0.03 if validated else 0.01, 0.4))
    axle_inertia = wheel_mass * radius**2 * draw(_uniform(0.25, 1.0))
    diameter_inertia = axle_inertia * draw(_log_uniform(0.51, 30.0))  # a disk: 0.5 + thickness
    yaw_inertia = chassis_mass * (half_track * draw(_uniform(0.2, 1.5))) ** 2
    u = draw(_uniform(0.1, 2.0))
    v = draw(_uniform(abs(1 - u) + 0.01, 1 + u - 0.01))

    castor_radius = radius * draw(_uniform(0.2, 1.0))
    reach = max(half_track * draw(_uniform(0.4, 2.0)), 1.1 * (radius + castor_radius))
    sides = draw(st.sampled_from(("front", "back") if validated else ("front", "back", "both")))
    pair = draw(st.booleans())
    spread = half_track * draw(_uniform(0.2, 0.8))
    xs = {"front": [reach], "back": [-reach], "both": [reach, -reach * draw(_uniform(0.6, 1.5))]}[sides]
    castors = tuple((x, y) for x in xs for y in ((spread, -spread) if pair else (0.0,)))
    # the COM between the axle and the castors, this share of the way to them
    share = draw(_uniform(0.05, 0.3) if validated else _uniform(0.0, 0.9))
    if sides == "both":  # on either side
        share *= draw(st.sampled_from((1, -1)))
        com_offset = share * (xs[0] if share > 0 else -xs[1])
    else:
        com_offset = share * xs[0]

    payload_fraction = draw(st.sampled_from((0.0, 1.0, None)))
    if payload_fraction is None:
        payload_fraction = draw(_uniform(0.05, 0.95))
    distance = 0.0
    if 0 < payload_fraction < 1:  # the base and payload COMs' own yaw inertia stays below 81 % of I_c
        furthest = math.sqrt(yaw_inertia * (1 - payload_fraction) / (chassis_mass * payload_fraction))
        distance = min(2 * half_track, furthest) * draw(_uniform(0.0, 0.9))
    bearing = draw(_uniform(-math.pi, math.pi))
    payload_offset = (distance * math.cos(bearing), distance * math.sin(bearing), draw(_uniform(-radius, half_track)))

    drives = draw(
        st.one_of(
            st.just(("tendon", "tendon")),
            st.tuples(*[st.sampled_from(("motor", "velocity", "position", "none"))] * 2),
        )
    )
    gear = draw(st.one_of(st.just(1.0), _log_uniform(1.0, 100.0)))
    total_weight_torque = (chassis_mass + 2 * wheel_mass) * 9.81 * radius  # [N m]
    armature = draw(st.one_of(st.just(0.0), _log_uniform(0.01, 5.0).map(lambda k: k * axle_inertia)))
    if validated:  # wheels that spin up within a physics step, or robots smaller and faster than the contact, slip
        assume((axle_inertia + armature) / ((chassis_mass + 2 * wheel_mass) * radius**2) >= 0.015)
        assume(half_track >= 0.08)
    angle = _uniform(-math.pi, math.pi)
    return DiffDriveDesign(
        chassis_mass=chassis_mass,
        chassis_yaw_inertia=yaw_inertia,
        com_offset=com_offset,
        wheel_mass=wheel_mass,
        wheel_axle_inertia=axle_inertia,
        wheel_diameter_inertia=diameter_inertia,
        wheel_radius=radius,
        half_track=half_track,
        wheel_armature=armature,
        com_height=draw(_uniform(-0.5 * radius, half_track)),
        chassis_inertia_ratios=(u, v),
        chassis_inertia_quat=draw(_unit_quaternion()),
        payload_fraction=payload_fraction,
        payload_offset=payload_offset,
        wheel_hub_fraction=draw(st.one_of(st.just(0.0), _uniform(0.1, 0.9))),
        castors=castors,
        castor_radius=castor_radius,
        castor_body=draw(st.booleans()),
        tyre=tyre or draw(st.sampled_from(generated.TYRES)),
        tyre_half_width=radius * draw(_uniform(0.1, 0.6)),
        tyre_friction=draw(_uniform(1.0 if validated else 0.5, 1.5)),
        contact_priority=draw(st.sampled_from((0, 1))),
        wheel_frames=draw(st.tuples(*[st.sampled_from(generated.WHEEL_FRAMES)] * 2)),
        wheel_axis_signs=draw(st.tuples(*[st.sampled_from((1, -1))] * 2)),
        wheel_origin_offset=draw(st.one_of(st.just(0.0), _uniform(-0.5 * radius, radius))),
        drives=drives,
        motor_gear=gear,
        motor_ctrl_limit=draw(st.sampled_from((None, 100 * total_weight_torque / gear))),
        servo_gain=draw(_log_uniform(0.1, 100.0)),
        axle_position=draw(
            st.one_of(
                st.just((0.0, 0.0, 0.0)),
                st.tuples(
                    _uniform(-half_track, half_track), _uniform(-half_track, half_track), _uniform(-radius, radius)
                ),
            )
        ),
        layout_yaw=draw(st.one_of(st.sampled_from((0.0, math.pi / 2, -math.pi / 2, math.pi)), angle)),
        home_yaw=draw(st.one_of(st.just(0.0), angle)),
        home_wheel_angles=draw(st.tuples(angle, angle)),
        keyframe=draw(st.booleans()),
        floor=draw(st.booleans()),
        names=draw(robot_names()),
    )


# --- checks ---------------------------------------------------------------------------------------


def _write(design: DiffDriveDesign, folder: str, *, exact: bool = True, defect: str | None = None, size=0.1) -> Path:
    return generated.write_robot(design, Path(folder) / "robot.xml", defect=defect, size=size, exact=exact)


def _assert_params(robot, design: DiffDriveDesign, rel: float) -> None:
    """Every parameter read back equals the design's, to ``rel`` (lengths to ``rel`` x L)."""
    got, want = robot.params, design.params
    for field in dataclasses.fields(want):
        scale = design.half_track if field.name == "com_offset" else 0.0
        a, b = getattr(got, field.name), getattr(want, field.name)
        assert a == pytest.approx(b, rel=rel, abs=rel * scale + 1e-300), (field.name, a, b)


def _assert_torque_motors(robot, design: DiffDriveDesign, rel: float) -> None:
    """Whatever drove the wheels in the file, one torque motor per wheel drives them now, and the changes say so."""
    model = robot.model
    wheel_joints = {w.joint_id for w in robot.wheels}
    for actuator in range(model.nu):
        if actuated_joints(model, actuator) & wheel_joints:
            assert actuator in (robot.right.actuator_id, robot.left.actuator_id), model.actuator(actuator).name
    kept = {
        getattr(design.names, f"{side}_actuator") for side, d in zip(("right", "left"), design.drives) if d == "motor"
    }
    for wheel, drive, side in zip(robot.wheels, design.drives, ("right", "left")):
        actuator = wheel.actuator_id
        assert model.actuator_trntype[actuator] == mujoco.mjtTrn.mjTRN_JOINT
        assert model.actuator_trnid[actuator, 0] == wheel.joint_id
        assert model.actuator_gaintype[actuator] == mujoco.mjtGain.mjGAIN_FIXED
        assert model.actuator_biastype[actuator] == mujoco.mjtBias.mjBIAS_NONE
        joint = wheel.joint_name
        name = getattr(design.names, f"{side}_actuator")
        if drive == "motor":
            assert model.actuator(actuator).name == name
            assert model.actuator_gear[actuator, 0] == pytest.approx(design.motor_gear, rel=rel)
        else:  # named <joint>_torque unless a motor the file keeps has that name
            added = f"{joint}_torque" + ("_1" if f"{joint}_torque" in kept else "")
            assert model.actuator(actuator).name == added
            assert f"added motor '{added}' (N m at the wheel) on wheel joint '{joint}'" in robot.changes
        if drive in ("velocity", "position"):
            assert f"removed {drive} actuator '{name}' on wheel joint '{joint}'" in robot.changes
    if design.drives == ("tendon", "tendon"):
        for tendon in (design.names.forward_tendon, design.names.turn_tendon):
            assert f"removed actuator '{tendon}' on tendon '{tendon}', which couples the wheels" in robot.changes


def _assert_frames(robot, design: DiffDriveDesign, tolerance: float) -> None:
    """P, the heading, the wheel signs and the COM height the robot model found are the design's."""
    layout = np.array([math.cos(design.layout_yaw), math.sin(design.layout_yaw), 0.0])
    np.testing.assert_allclose(robot.heading, layout, atol=tolerance)
    np.testing.assert_allclose(robot.axle_midpoint, design.axle_position, atol=tolerance * design.half_track)
    assert (robot.right.sign, robot.left.sign) == design.wheel_axis_signs
    total = design.chassis_mass + 2 * design.wheel_mass
    com_height = design.wheel_radius + design.chassis_mass * design.com_height / total
    assert robot.com_height == pytest.approx(com_height, abs=tolerance * design.half_track)
    assert ("the file has no floor: added a ground plane at z = 0" in robot.changes) == (not design.floor)
    raised = [c for c in robot.changes if c.startswith("set contact priority")]
    assert len(raised) == (0 if design.contact_priority > 0 else 2 + len(design.castors))


def _expected_assumptions(robot, design: DiffDriveDesign) -> set[str]:
    notes = set()
    if design.tyre == "cylinder":
        width = 2 * design.tyre_half_width * 1e3
        notes |= {
            f"wheel '{w.joint_name}' collides as a {width:.0f} mm wide cylinder, whose contact patch scrubs in turns "
            "(the ideal model assumes a point contact; the extended model covers its scrub, docs/derivation.md)"
            for w in robot.wheels
        }
    return notes


# --- properties -----------------------------------------------------------------------------------


@pytest.mark.slow
@settings(max_examples=_examples(4.0))
@given(design=designs())
def test_generated_robot_loads_with_the_parameters_it_was_built_with(design):
    """Written exactly (shortest round-trip text), every parameter reads back to 1e-9."""
    with tempfile.TemporaryDirectory() as folder:
        robot = load_robot(_write(design, folder), wheels=design.names.wheels)
    note(f"changes: {robot.changes}\nassumptions: {robot.assumptions}")
    rel = 1e-9 if generated.EXACT_XML else 1e-4
    _assert_params(robot, design, rel)
    _assert_torque_motors(robot, design, rel)
    _assert_frames(robot, design, rel)
    if generated.EXACT_XML:
        assert set(robot.assumptions) == _expected_assumptions(robot, design)


@settings(max_examples=_examples(2.0))
@given(design=designs())
def test_robot_written_at_mujocos_six_digits_loads_with_its_parameters_to_1e_4(design):
    """MuJoCo's own writer (6 significant digits, like a hand-written file): still a differential
    drive, and its parameters within the rounding (each number 5e-6 relative; composites 1e-4)."""
    with tempfile.TemporaryDirectory() as folder:
        robot = load_robot(_write(design, folder, exact=False), wheels=design.names.wheels)
    _assert_params(robot, design, 1e-4)
    _assert_torque_motors(robot, design, 1e-4)
    _assert_frames(robot, design, 1e-4)


def _grip_used(robot, friction: float, duration: float = DURATION) -> float:
    """Peak lateral acceleration v omega [g] of the analytic model over the validation's profiles,
    over the tyre friction: the analytic model rolls whatever the grip; MuJoCo's tyres slide beyond it."""
    params = robot.params
    scale = castor_first(params) * default_torque_scale(params, robot.com_height)
    plant = AnalyticPlant(params, timestep=robot.timestep, batch_size=len(PROFILES))
    with np.errstate(over="ignore", invalid="ignore"):
        traces = run_open_loop(plant, list(PROFILES), duration=duration, torque_scale=scale)
    speed, turn = (traces.wheel_speeds @ params.forward_kinematics.T).transpose(2, 0, 1)  # v [m/s], omega [rad/s]
    return float(np.max(np.abs(speed * turn))) / (9.81 * friction)


@pytest.mark.slow
@settings(max_examples=_examples(0.5, least=4))
@given(design=designs(tyre="sphere", validated=True))
def test_point_contact_robot_meets_the_open_loop_bar(design):
    with tempfile.TemporaryDirectory() as folder:
        robot = load_robot(_write(design, folder), wheels=design.names.wheels)
    assume(_grip_used(robot, design.tyre_friction) <= 0.5)
    result = validate(robot, duration=DURATION)
    gaps = {p.name: row["position_gap_fraction"] for p, row in zip(result.profiles, result.rows[result.physics])}
    matched = {p.name: row["position_gap_fraction"] for p, row in zip(result.profiles, result.rows[MATCHED])}
    note(
        f"{result.physics} on RK4: gaps {gaps}; matched {matched}; slip {[r['max_wheel_slip_m_s'] for r in result.rows[MATCHED]]}"
    )
    assert all(gap <= BAR for gap in gaps.values()), gaps  # the robot's own equations, integrated accurately
    assert all(gap <= MATCHED_BAR for gap in matched.values()), matched  # the same, stepped as MuJoCo steps


@pytest.mark.slow
@settings(max_examples=_examples(0.1, least=2))
@given(design=designs(tyre="cylinder", validated=True))
def test_cylinder_tyre_robot_validates_with_its_scrub(design):
    """Cylinder tyres scrub (their bar is per robot, models/*/README.md): the validation runs and
    its extended model carries the scrub."""
    with tempfile.TemporaryDirectory() as folder:
        robot = load_robot(_write(design, folder), wheels=design.names.wheels)
    result = validate(robot, duration=DURATION)
    assert result.physics == "extended"
    assert any(line.startswith("tyre scrub:") for line in result.extended_terms)
    assert all(math.isfinite(row["position_gap_fraction"]) for row in result.rows[result.headline])


def test_castors_in_front_and_behind_with_the_com_over_the_axle_get_a_torque(tmp_path):
    """The robot tips over its rear castor accelerating and its front one braking, not over the
    wheels' line: a COM over the axle still gets a torque (it got 0 N m while the bound assumed one
    castor on the COM's side), and the shipped robots keep theirs."""
    from ddmr_mj.mj.analysis import support_span

    for name in ("ddmr", "pioneer3dx"):  # one castor on the COM's side: the same bound either way
        shipped = load_robot(name)
        span = support_span(shipped)
        assert default_torque_scale(shipped.params, shipped.com_height, span) == default_torque_scale(
            shipped.params, shipped.com_height
        )  # the same bits
    design = DiffDriveDesign(com_offset=0.0, castors=((0.4, 0.0), (-0.4, 0.0)))
    robot = load_robot(generated.write_robot(design, tmp_path / "robot.xml"))
    result = validate(robot, duration=0.5)
    assert result.torque_scale > 0
    assert all(row["position_gap_fraction"] <= BAR for row in result.rows[result.physics])
    assert all(row["position_gap_fraction"] <= MATCHED_BAR for row in result.rows[result.headline])


def _expected_error(defect: str, names: RobotNames) -> str:
    left = re.escape(names.left_wheel)
    return {
        "missing_wheel": rf"^robot has no joint named '{left}'; pass --wheels RIGHT_JOINT,LEFT_JOINT \(hinge joints: ",
        "wheel_not_hinge": rf"^wheel joint '{left}' is not a hinge$",
        "non_coaxial_axes": r"^wheels are not coaxial: the two wheel hinge axes are not parallel$",
        "non_coaxial_offset": r"^wheels are not coaxial: the line between the wheel hinges is not their axis$",
        "tilted_axle": r"^wheels are not coaxial in the home pose: the axle is not horizontal$",
        "coincident_wheels": r"^wheels are not coaxial: both wheel hinges sit at the same point$",
        "third_driven_wheel": r"^robot has 3 driven wheels \(.*\); a differential drive has exactly two$",
        "fixed_base": r"^robot has no free base: no free joint above the wheels$",
        "planar_base": r"^robot has no free base: no free joint above the wheels$",
        "separate_free_bodies": r"^the two wheels hang from different free bodies$",
        "wheel_without_collision": rf"^wheel '{left}' has no collision geometry$",
        "suspended_wheel": r"^wheel body '.*' is not rigidly mounted on the base$",
        "wheel_with_two_joints": r"^wheel body '.*' has more than its hinge joint$",
        "two_motors": rf"^wheel joint '{left}' has more than one motor$",
        "massless_chassis": r"does not compile: Error: mass and inertia of moving bodies must be larger than mjMINVAL",
        "negative_chassis_mass": r": body .* has a negative mass \(-[0-9.e+-]+ kg\)$",
        "massless_wheel": r"does not compile: Error: mass and inertia of moving bodies must be larger than mjMINVAL",
        "negative_wheel_mass": r": body .* has a negative mass \(-[0-9.e+-]+ kg\)$",
        "zero_wheel_inertia": r"does not compile: Error: mass and inertia of moving bodies must be larger than mjMINVAL",
        "negative_payload_mass": r": body .* has a negative mass \(-[0-9.e+-]+ kg\)$",
        "negative_hub_mass": r": body .* has a negative mass \(-[0-9.e+-]+ kg\)$",
    }[defect]


_SIZES = {  # what each defect's size may be: clearly broken, never at the loader's tolerance
    "non_coaxial_axes": _uniform(0.01, 1.5),  # rad
    "non_coaxial_offset": _uniform(0.01, 1.0),  # x L
    "tilted_axle": _uniform(0.01, 1.0),  # x L
}


@st.composite
def broken_robots(draw):
    defect = draw(st.sampled_from(sorted(DEFECTS)))
    return draw(designs()), defect, draw(_SIZES.get(defect, _uniform(0.01, 2.0)))


def test_every_defect_has_its_expected_message():
    for defect in DEFECTS:
        assert _expected_error(defect, RobotNames())


@pytest.mark.slow
@settings(max_examples=_examples(4.0))
@given(case=broken_robots())
def test_broken_robot_gets_its_one_line_error(case):
    design, defect, size = case
    with tempfile.TemporaryDirectory() as folder:
        path = _write(design, folder, defect=defect, size=size)
        with pytest.raises(DdmrError) as caught:  # any other exception fails the test with its traceback
            load_robot(path, wheels=design.names.wheels)
    message = str(caught.value)
    note(message)
    assert "\n" not in message and message.strip() == message
    assert re.search(_expected_error(defect, design.names), message), message


@pytest.mark.parametrize("defect", ["negative_hub_mass", "non_coaxial_axes", "third_driven_wheel"])
def test_cli_reports_a_broken_generated_robot_in_one_line(tmp_path, capsys, defect):
    from ddmr_mj.cli import run_main
    from experiments.validate import main

    design = DiffDriveDesign(wheel_hub_fraction=0.3, names=RobotNames(right_wheel="wheel_r", left_wheel="wheel_l"))
    path = generated.write_robot(design, tmp_path / "robot.xml", defect=defect)
    out = tmp_path / "runs"
    code = run_main(main, ["--model", str(path), "--wheels", "wheel_r,wheel_l", "--out", str(out), "--study", "false"])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2
    assert len(err) == 1 and err[0].startswith("error: "), err
    assert re.search(_expected_error(defect, design.names), err[0].removeprefix("error: ")), err
    assert not out.exists() or not any(out.iterdir())
