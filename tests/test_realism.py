"""--realism: the levels, their items' flags, and the shipped robots' as-built profiles."""

import json
import math

import numpy as np
import pytest

from ddmr_mj.core.errors import DdmrError
from ddmr_mj.core.realism import LAB_POSE, RealismConfig, drive_of
from ddmr_mj.mj.as_built import load_as_built
from ddmr_mj.mj.loading import models_dir, resolve_model

ROBOTS = ("ddmr", "pioneer3dx", "turtlebot3_burger")


@pytest.mark.parametrize("name", ROBOTS)
def test_every_shipped_robot_has_a_profile_with_a_source_for_each_number(name):
    profile = load_as_built(resolve_model(name))
    raw = json.loads((models_dir() / name / "as_built.json").read_text())
    tyres = ("tyres",) if "tyres" in raw else ()  # optional: the file's contact without
    for section in ("motor", "control", "encoders", "imu", *tyres):
        numbers = [key for key in raw[section] if key != "sources"]
        assert numbers and set(numbers) <= set(raw[section]["sources"]), section
    assert profile.control_rate > 0 and profile.encoder_ticks > 0
    assert len(profile.describe()) == len(raw["motor"]["sources"]) + 6 + 2 * len(tyres)


def test_the_turtlebot_profile_is_its_datasheets():
    profile = load_as_built(resolve_model("turtlebot3_burger"))
    assert profile.control_rate == 50.0 and profile.encoder_ticks == 4096
    assert math.isclose(profile.gyro[0], math.radians(0.005), rel_tol=2e-3)  # MPU-6050: 0.005 deg/s/sqrt(Hz)
    assert math.isclose(profile.motor.stall_torque, 1.4, rel_tol=1e-9)


def test_the_levels_give_their_loops():
    profile = load_as_built(resolve_model("turtlebot3_burger"))
    built = drive_of(RealismConfig(level="as-built"), profile, seed=4)
    assert built.control_period == pytest.approx(0.02) and built.delay == pytest.approx(0.02)
    assert built.estimator == "gyro-odometry" and built.motor == profile.motor and built.seed == 4
    assert built.sensors.encoder_ticks == 4096 and built.sensors.pose_rate is None
    lab = drive_of(RealismConfig(level="lab"), profile)
    assert lab.estimator == "ekf" and lab.sensors.pose_rate == LAB_POSE["pose_rate"]
    assert lab.sensors.pose_latency == LAB_POSE["pose_latency"] and lab.sensors.pose_sigma == LAB_POSE["pose_sigma"]


def test_each_item_overrides_its_level():
    profile = load_as_built(resolve_model("ddmr"))
    drive = drive_of(
        RealismConfig(level="as-built", control_rate=20.0, delay=0.05, estimator="odometry", encoder_ticks=64,
                      gyro_noise_scale=10.0, drive="torque"),
        profile,
    )  # fmt: skip
    assert drive.control_period == pytest.approx(0.05) and drive.delay == 0.05 and drive.estimator == "odometry"
    assert drive.sensors.encoder_ticks == 64 and drive.motor is None
    np.testing.assert_allclose(drive.sensors.gyro_noise_density, 10 * profile.gyro[0])
    ideal_at_100 = drive_of(RealismConfig(control_rate=100.0))  # the ideal robot, at 100 Hz: no profile read
    assert ideal_at_100.control_period == pytest.approx(0.01) and ideal_at_100.estimator == "truth"
    assert ideal_at_100.motor is None and ideal_at_100.delay == 0.0
    supply = drive_of(RealismConfig(level="as-built", supply_voltage=6.0), profile)
    assert supply.motor.supply_voltage == 6.0


def test_a_level_that_needs_the_profile_is_refused_without_one():
    with pytest.raises(DdmrError, match="needs the robot's as_built.json"):
        drive_of(RealismConfig(level="lab"))
    with pytest.raises(DdmrError, match="needs the robot's as_built.json"):
        drive_of(RealismConfig(drive="dcmotor"))
