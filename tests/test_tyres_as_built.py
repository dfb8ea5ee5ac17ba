"""The robot as built on MuJoCo: its tyres' contact from its profile, and the inner laws' margin for
the measured wheel speed (docs/as-built.md, "The TurtleBot's tyres as built")."""

import dataclasses
import json
import math
import shutil

import numpy as np
import pytest
from lab_robots import TURTLEBOT_LAB, turtlebot_lab_run

from ddmr_mj.core.config import ValidationConfig
from ddmr_mj.core.digital import DigitalDrive
from ddmr_mj.core.errors import DdmrError
from ddmr_mj.core.realism import RealismConfig, drive_of
from ddmr_mj.core.schema import with_overrides
from ddmr_mj.core.sensing import SensorSpec
from ddmr_mj.mj import gliding
from ddmr_mj.mj.analysis import settled
from ddmr_mj.mj.as_built import load_as_built, settings_for_drive
from ddmr_mj.mj.loading import load_robot, resolve_model
from ddmr_mj.mj.settings import ModelSettings

TURTLEBOT = ("wheel_right_joint", "wheel_left_joint")


def test_the_margin_keeps_the_command_within_the_envelope_up_to_it_faster():
    """With a margin m the bounded law's torque is at most what the motor gives at the measured speed
    plus m (and at the reference plus m), so also at every true speed up to m faster; below the
    corner less m it is the law without a margin."""
    import ddmr_mj as dd
    from ddmr_mj.core.feasible import BoundedWheelSpeedGFTSMC, bounded_inner_torque

    params, limit, corner, no_load, margin = dd.paper_table1(), 0.5, 8.0, 10.0, 0.4
    plain = BoundedWheelSpeedGFTSMC(params, limit, 1e-3, envelope=(corner, no_load))
    margined = BoundedWheelSpeedGFTSMC(params, limit, 1e-3, envelope=(corner, no_load, margin))
    speeds = np.array([[2.0, 2.0], [9.0, 2.0], [9.5, -9.5], [7.0, 2.0]])
    references = np.array([[4.0, 1.0], [9.2, 2.5], [12.0, -12.0], [7.8, 2.0]])
    zero = np.zeros((4, 2))
    without, within = (bounded_inner_torque([law], speeds, references, zero) for law in (plain, margined))

    def most(speed):  # the motor's line beyond the corner, written out
        return np.clip(limit * (no_load - speed) / (no_load - corner), -limit, limit)

    np.testing.assert_allclose(within[0], without[0])  # far below the corner: as without
    assert within[1, 0] == pytest.approx(most(9.2 + margin))  # at its reference, m faster ...
    assert within[1, 0] < without[1, 0]  # ... less than without
    # both ways, towards references beyond the no-load speed (taken at it): braking, as if m beyond it
    np.testing.assert_allclose(within[2], [most(no_load + margin), -most(no_load + margin)])
    assert within[3, 0] == pytest.approx(most(7.8 + margin))  # within m below the corner: on the line
    assert without[3, 0] > within[3, 0]


def test_the_margin_is_one_encoder_count_per_control_period_at_most_half_the_envelopes_fall():
    import ddmr_mj as dd
    from ddmr_mj.core.feasible import TractionLimits

    counted = DigitalDrive(control_period=0.02, sensors=SensorSpec(encoder_ticks=4096), estimator="ekf")
    assert counted.wheel_speed_resolution(1e-3) == pytest.approx(2 * math.pi / 4096 / 0.02)  # 0.077 rad/s
    every_step = DigitalDrive(sensors=SensorSpec(encoder_ticks=4096), estimator="ekf")
    assert every_step.wheel_speed_resolution(1e-3) == pytest.approx(2 * math.pi / 4096 / 1e-3)  # the step's
    assert DigitalDrive(control_period=0.02).wheel_speed_resolution(1e-3) == 0.0  # the truth, sampled
    exact = DigitalDrive(control_period=0.02, sensors=SensorSpec(), estimator="ekf")
    assert exact.wheel_speed_resolution(1e-3) == 0.0  # exact angles
    params = dd.paper_table1()

    def limits(margin):
        return TractionLimits.from_robot(params, 0.5, 1.0, 1.0, max_wheel_speed=2.0, no_load_wheel_speed=3.0, wheel_speed_margin=margin)  # fmt: skip

    assert limits(0.2).envelope_margin == 0.2  # below half the fall of 1 rad/s: all of it
    assert limits(0.9).envelope_margin == 0.5  # a coarser measurement: half the fall
    assert TractionLimits.from_robot(params, 0.5, 1.0, 1.0, wheel_speed_margin=0.9).envelope_margin == 0.0  # no motor
    for bad in (-0.1, math.nan, math.inf, True):
        with pytest.raises(DdmrError, match=r"^the wheel-speed margin must be a finite number of rad/s >= 0, got"):
            limits(bad)


def test_the_turtlebots_profile_gives_its_tyres_and_each_flag_overrides_them():
    profile = load_as_built(resolve_model("turtlebot3_burger"))
    assert profile.tyre_contact == ((0.02, 1.0), (0.8, 0.9, 0.001))
    assert "tyres.solref" in profile.loop_sources and "tyres.solimp" in profile.loop_sources
    assert load_as_built(resolve_model("pioneer3dx")).tyre_contact is None  # point contacts: the file's
    assert drive_of(RealismConfig(level="lab"), profile).tyre_contact == profile.tyre_contact
    assert drive_of(RealismConfig(level="as-built", tyre_contact="file"), profile).tyre_contact is None
    with pytest.raises(DdmrError, match="^--tyre-contact picks the profile's tyres or the file's: it takes --realism as-built or lab$"):  # fmt: skip
        RealismConfig(tyre_contact="file")  # at ideal: refused as the configuration is made
    with pytest.raises(DdmrError, match="^unknown tyre contact 'soft'; choose one of profile, file$"):
        RealismConfig(level="lab", tyre_contact="soft")
    with pytest.raises(DdmrError, match="^--tyre-contact picks"):
        ValidationConfig(tyre_contact="profile")


@pytest.mark.parametrize(
    ("tyres", "message"),
    [
        ({"solref": [0.02, 1.0], "solimp": [0.8, 0.9, 0.001]}, "its tyres have no 'sources'"),
        ({"solref": [0.02], "solimp": [0.8, 0.9, 0.001], "sources": {"solref": "s", "solimp": "s"}},
         "tyres field 'solref' must be 2 finite numbers, got \\[0.02\\]"),
        ({"solref": [0.02, 1.0], "solimp": [0.8, float("nan"), 0.001], "sources": {"solref": "s", "solimp": "s"}},
         "tyres field 'solimp' must be 3 finite numbers"),
        ({"solref": [0.02, 1.0], "solimp": [0.8, 0.9, 0.001], "sources": {"solref": "s"}},
         "tyres field 'solimp' has no source"),
        ({"solref": [0.02, True], "solimp": [0.8, 0.9, 0.001], "sources": {"solref": "s", "solimp": "s"}},
         "tyres field 'solref' must be 2 finite numbers"),
        ({"solref": "soft", "solimp": [0.8, 0.9, 0.001], "sources": {"solref": "s", "solimp": "s"}},
         "tyres field 'solref' must be 2 finite numbers, got 'soft'"),
        ({"solref": [0.02, -1.0], "solimp": [0.8, 0.9, 0.001], "sources": {"solref": "s", "solimp": "s"}},
         "tyres solref takes a time constant and damping ratio > 0 or a stiffness and damping <= 0"),
        ({"solref": [0.02, 1.0], "solimp": [0.9, 0.8, 0.001], "sources": {"solref": "s", "solimp": "s"}},
         "tyres solimp takes 0 < dmin <= dmax < 1 and a width > 0, got \\[0.9, 0.8, 0.001\\]"),
        ("soft", "its tyres must be a section with solref, solimp and sources, got 'soft'"),
    ],
)  # fmt: skip
def test_a_bad_tyres_section_is_one_line(tmp_path, tyres, message):
    folder = tmp_path / "robot"
    shutil.copytree(resolve_model("turtlebot3_burger").parent, folder)
    profile = json.loads((folder / "as_built.json").read_text())
    (folder / "as_built.json").write_text(json.dumps({**profile, "tyres": tyres}))
    with pytest.raises(DdmrError, match=message) as error:
        load_as_built(folder / "scene.xml")
    assert "\n" not in str(error.value)


def test_the_tyres_as_built_reach_the_floor_contact_and_keep_a_scrubbing_tyre_down():
    """Read through data.contact: the lab TurtleBot's tyre and castor contacts take the profile's
    solref and solimp. MuJoCo's lift speed of a sliding contact, c k imp d / (mu b), is then above
    the tyres' scrub on the reference's circle (its turn rate times half the 18 mm tyre, each of
    the two contact points at a tyre's ends sliding that fast), and the file's rigid contact's is
    far below it (docs/derivation.md, "Sliding tyres: MuJoCo's gliding")."""
    path = resolve_model("turtlebot3_burger")
    drive = drive_of(RealismConfig(level="lab"), load_as_built(path))
    built = load_robot(path, wheels=TURTLEBOT, settings=settings_for_drive(ModelSettings(), drive))
    data = settled(built)
    floor = built.model.geom("floor").id
    touching = [data.contact[i] for i in range(data.ncon) if floor in (data.contact[i].geom1, data.contact[i].geom2)]
    assert len(touching) == 5  # two points on each cylinder, the castor's one
    for contact in touching:
        np.testing.assert_allclose(contact.solref, [0.02, 1.0])
        np.testing.assert_allclose(contact.solimp, [0.8, 0.9, 0.001, 0.5, 2.0])
    half_width = built.model.geom("wheel_right").size[1]
    scrub = 0.7 * half_width  # [m/s] at the 0.7 rad/s of the TurtleBot's reference, slowed by its motor
    rigid = load_robot(path, wheels=TURTLEBOT)
    assert gliding.lift_speed(built, data) > 1.3 * scrub > 20 * gliding.lift_speed(rigid)


@pytest.mark.slow
def test_the_mujoco_turtlebot_holds_its_circle_on_its_tyres_as_built_and_not_on_the_rigid_file(monkeypatch):
    """On its 18 mm cylinders with the profile's contact, the MuJoCo TurtleBot holds its reference
    within 20 s from both of the paper's starts, its command within the motor's envelope at every
    step; on the file's rigid contact its scrubbing tyres glide and its heading stays off."""
    bar, outside, result = turtlebot_lab_run(monkeypatch, "mujoco")
    assert result.limits.wheel_speed_margin == pytest.approx(2 * math.pi / 4096 / 0.02)
    assert np.all(bar < 19.5) and np.all(outside == 0), (bar, outside)
    bar, _, _ = turtlebot_lab_run(monkeypatch, "mujoco", **{"realism.tyre_contact": "file"})
    assert np.all(bar == math.inf), bar


def test_the_drive_reports_the_tyres_it_ran_on():
    from ddmr_mj.core.realism import describe_drive

    profile = load_as_built(resolve_model("turtlebot3_burger"))
    described = describe_drive(drive_of(RealismConfig(level="lab"), profile), profile)
    assert described["tyre_contact"] == {"solref": [0.02, 1.0], "solimp": [0.8, 0.9, 0.001]}
    assert describe_drive(dataclasses.replace(drive_of(RealismConfig(level="lab"), profile), tyre_contact=None))[
        "tyre_contact"
    ] is None  # fmt: skip


def test_the_sweep_engine_runs_the_tyres_as_built_unless_its_contact_is_set():
    """A sweep point as built on the TurtleBot: its MuJoCo robot takes the profile's tyres, a
    --contact.solref or --contact.solimp of the sweep's own wins over them, and its feasible
    cascade's limits carry the encoders' margin."""
    from ddmr_mj.core.config import SweepConfig
    from ddmr_mj.core.sweep_plan import plan_runs
    from ddmr_mj.studies import sweep

    point = with_overrides(SweepConfig(), {**{k: v for k, v in TURTLEBOT_LAB.items() if "laws" not in k}, "seeds": "1"})
    settings = sweep.plant_settings(point)
    drive = drive_of(point.realism, load_as_built(resolve_model("turtlebot3_burger")))
    built = settings_for_drive(settings, drive)
    assert (built.solref, built.solimp) == ((0.02, 1.0), (0.8, 0.9, 0.001))
    own = dataclasses.replace(settings, solref=(0.004, 1.0))
    assert (settings_for_drive(own, drive).solref, settings_for_drive(own, drive).solimp) == ((0.004, 1.0), (0.8, 0.9, 0.001))  # fmt: skip
    run = next(run for run in plan_runs(point) if run.cascade == "feasible" and run.plant == "mujoco")
    setup, _ = sweep._setup(point, run)
    assert setup.robot.model.geom("wheel_right").solref.tolist() == [0.02, 1.0]
    assert setup.make_cascade().limits.wheel_speed_margin == pytest.approx(2 * math.pi / 4096 / 0.02)
