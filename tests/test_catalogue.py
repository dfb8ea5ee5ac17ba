"""A catalogue of bad inputs, one table: each gets one line naming the problem, exit status 2, and no folder.

Every entry runs a command line in this process through the experiments' own wrapper
(:func:`ddmr_mj.cli.run_main`); all of them fail before any simulation, so the whole table takes
seconds. The last test prints how many entries ran.
"""

import importlib
import json
import typing

import pytest

from ddmr_mj.cli import run_main
from ddmr_mj.core.config import (
    ExperimentConfig,
    GridConfig,
    ReferencesConfig,
    SmcStepConfig,
    SweepConfig,
    ValidationConfig,
)
from ddmr_mj.core.schema import leaves
from ddmr_mj.studies.as_built_study import AsBuiltStudyConfig
from ddmr_mj.studies.scorecard import ScorecardConfig

BAD_FILES = {
    "empty.xml": "",
    "broken.xml": "<mujoco><worldbody><geom",
    "urdf.xml": '<robot name="r"/>',
    "nocompile.xml": '<mujoco><worldbody><geom type="box" size="a b c"/></worldbody></mujoco>',
    "nowheels.xml": (
        '<mujoco><worldbody><geom type="plane" size="5 5 .1"/><body pos="0 0 .1"><freejoint/>'
        '<geom type="box" size=".1 .1 .1"/></body></worldbody></mujoco>'
    ),
    "unknown.json": '{"experiment": "circle", "config": {"nope": 1}}',
    "other.json": '{"experiment": "grid", "config": {}}',
    "notjson.json": "not json",
    "noconfig.json": '{"experiment": "circle"}',
    "afile": "",
}

# (experiment, arguments ({dir}: a folder holding BAD_FILES), a fragment of the expected line)
CATALOGUE = [
    # robot files
    ("circle", "--model {dir}/missing.xml", "MJCF file not found"),
    ("circle", "--model {dir}/empty.xml", "the file is empty"),
    ("circle", "--model {dir}/broken.xml", "malformed XML"),
    ("circle", "--model {dir}/urdf.xml", "root element is <robot>"),
    ("circle", "--model {dir}/nocompile.xml", "does not compile"),
    ("circle", "--model {dir}/nowheels.xml", "no joint named 'right_wheel'"),
    ("validate", "--model {dir}/nowheels.xml", "no joint named 'right_wheel'"),
    # the robot as built: its profile beside it
    ("validate", "--model {dir}/noprofile/robot.xml --realism as-built", "no as_built.json beside"),
    (
        "validate",
        "--model {dir}/badprofile/robot.xml --realism as-built",
        "motor field 'stall_torque_Nm' must be a number",
    ),
    ("validate", "--model {dir}/nosource/robot.xml --realism as-built", "motor field 'gear' has no source"),
    (
        "validate",
        "--model {dir}/weakmotor/robot.xml --realism as-built",
        "motor nominal no-load speed must be a positive finite number",
    ),
    # the loop as built (--realism): out of range, and what does not fit the physics step or the run
    ("circle", "--control-rate 0", "control rate must be a positive finite number"),
    ("circle", "--delay -0.01", "delay must be a finite number >= 0"),
    ("circle", "--encoder-ticks 0", "encoder ticks must be a positive whole number"),
    ("circle", "--gyro-noise-scale -1", "gyro noise scale must be a finite number >= 0"),
    ("circle", "--realism.pose-rate 0", "pose rate must be a positive finite number"),
    ("circle", "--realism.pose-latency -1", "pose latency must be a finite number >= 0"),
    ("circle", "--realism.pose-sigma -1", "pose sigma must be a finite number >= 0"),
    ("circle", "--realism.supply-voltage -12", "supply voltage must be a positive finite number"),
    ("circle", "--control-rate 300", "control period must be a whole number of physics steps"),
    ("circle", "--delay 100", "delay 100 s is longer than the run"),
    ("circle", "--realism lab --realism.pose-rate 300", "the external pose's period must be a whole number of physics"),
    ("circle", "--realism as-built --model {dir}/noprofile/robot.xml", "no as_built.json beside"),
    ("circle", "--realism as-built --model {dir}/nocontrol/robot.xml", "has no 'control' section"),
    (
        "circle",
        "--realism lab --model {dir}/badimu/robot.xml",
        "imu field 'gyro_bias_rad_s' must be a finite number >= 0",
    ),
    (
        "circle",
        "--realism lab --model {dir}/fewticks/robot.xml",
        "encoders field 'ticks_per_revolution' must be a whole",
    ),
    ("claims", "--realism lab", "the claims are the paper's, about its ideal loop"),
    ("circle", "--gyro-noise-scale 2", "--gyro-noise-scale scales the profile's gyro"),
    ("circle", "--back-emf measured", "--back-emf is where a DC motor's voltage compensates its back-EMF"),
    ("circle", "--tyre-contact file", "--tyre-contact picks the profile's tyres or the file's"),
    ("validate", "--tyre-contact profile", "--tyre-contact picks the profile's tyres or the file's"),
    ("circle", "--realism as-built --estimator truth --encoder-ticks 64", "the sensors' flags would go unused"),
    ("circle", "--realism as-built --realism.pose-rate 50", "only the ekf fuses an external pose"),
    ("circle", "--realism lab --realism.pose-sigma 0", "the EKF fuses an external pose by its noise"),
    ("circle", "--predict", "--predict carries the estimate over the loop's delay, and this loop has none"),
    ("circle", "--realism as-built --delay 0 --predict", "this loop has none: give --delay"),
    ("circle", "--realism as-built --predict maybe", "realism.predict must be true or false"),
    ("as_built", "--rates 1000,300", "control period must be a whole number of physics steps"),
    ("sweep", "--realism lab --vary realism.control_rate=300", "control period must be a whole number of physics"),
    ("as_built", "--rates 100,0", "--rates values must be finite and positive"),
    ("as_built", "--delays 0,-1", "--delays values must be finite and >= 0"),
    ("as_built", "--rates 100,100", "--rates takes at least one value, each once"),
    ("as_built", "--robots {dir}/noprofile/robot.xml", "no as_built.json beside"),
    ("as_built", "--seeds 0", "seeds and starts must be positive integers"),
    ("as_built", "--resume {dir}/afile", "no config.json there"),
    ("circle", "--wheels a,b", "no joint named 'a'"),
    ("circle", "--model turtlebot3_burger", "no joint named 'right_wheel'"),
    # robots that are not a differential drive, each way the adapter checks
    (
        "circle",
        "--model {dir}/skewed.xml",
        "wheels are not coaxial: the line between the wheel hinges is not their axis",
    ),
    ("circle", "--model {dir}/tilted.xml", "wheels are not coaxial: the two wheel hinge axes are not parallel"),
    ("circle", "--model {dir}/samepoint.xml", "wheels are not coaxial: both wheel hinges sit at the same point"),
    ("validate", "--model {dir}/threewheels.xml", "robot has 3 driven wheels"),
    ("validate", "--model {dir}/fixedbase.xml", "robot has no free base"),
    ("validate", "--model {dir}/sliding.xml", "wheel joint 'left_wheel' is not a hinge"),
    ("validate", "--model {dir}/zeromass.xml", "mass and inertia of moving bodies must be larger than mjMINVAL"),
    ("validate", "--model {dir}/negativemass.xml", "negative mass"),
    ("sweep", "--model {dir}/negativeinertia.xml", "negative inertia"),
    ("validate", "--model {dir}/nowheels.xml --wheels right_wheel,right_wheel", "no joint named 'right_wheel'"),
    # output folder and --config
    ("circle", "--out /proc/ddmr-mj", "cannot be written"),
    ("circle", "--out {dir}/afile", "exists and is not a folder"),
    ("sweep", "--out {dir}/afile", "exists and is not a folder"),
    ("bench", "--out /proc/ddmr-mj", "cannot be written"),
    ("circle", "--config {dir}/missing.json", "no such file"),
    ("circle", "--config {dir}/notjson.json", "is not JSON"),
    ("circle", "--config {dir}/noconfig.json", "holds no 'config' table"),
    ("circle", "--config {dir}/other.json", "configuration of 'grid', not of 'circle'"),
    ("circle", "--config {dir}/unknown.json", "unknown config field 'nope'"),
    # renderer and video (an unavailable GL backend in a fresh process: test_circle.py)
    ("circle", "--renderer nope", "unknown renderer 'nope'"),
    ("circle", "--renderer osmesa", "cannot switch to 'osmesa'"),
    ("circle", "--fps 10", "--fps must be a finite number of at least 25"),
    ("circle", "--fps nan --renderer none", "--fps must be a finite number of at least 25"),
    ("circle", "--width 8", "video size must be at least 16x16 px"),
    ("circle", "--height 100000", "offscreen buffer"),
    ("circle", "--width abc", "argument --width: invalid int value: 'abc'"),
    ("circle", "--video-setting fast", "argument --video-setting: invalid choice: 'fast'"),
    # flags that do not exist, and durations too long to hold
    ("circle", "--nope 1", "unrecognized arguments: --nope 1"),
    ("bench", "--nope", "unrecognized arguments: --nope"),
    ("sweep", "--workers abc", "argument --workers: invalid int value: 'abc'"),
    ("circle", "--duration 1e9", "9e+12 robot-steps would need about"),
    ("validate", "--duration 1e7", "robot-steps would need about"),
    ("smc_step", "--timesteps 1e-9", "robot-steps would need about"),
    ("claims", "--duration 1e9", "1e+12 samples) would need about"),
    ("sweep", "--duration 1e7", "1e+10 samples) would need about"),
    ("circle", "--timestep 1", "the robot is not at rest after standing 50 s (50 steps of 1 s)"),
    ("sweep", "--timestep 1", "the robot is not at rest after standing"),
    ("validate", "--timestep 0.005", "the robot is not at rest after standing 0.25 s (50 steps of 0.005 s)"),
    ("grid", "--timestep 0.01", "the robot is not at rest after standing"),
    ("references", "--experiment.robot.timestep 0.02", "the robot is not at rest after standing"),
    ("circle", "--timestep 1e-300", "timestep must be at least 1e-06 s"),
    # extreme numbers: overflow, less than a step, a motor limit above the grip, starts beyond MuJoCo's bound
    ("circle", "--duration 1e308", "is more than 1e+12 steps"),
    ("sweep", "--duration 1e308", "is more than 1e+12 steps"),
    ("claims", "--duration 1e308", "is more than 1e+12 steps"),
    ("circle", "--duration 1e-300", "is shorter than one 0.001 s step"),
    ("validate", "--timestep 0.5 --duration 0.1", "a duration of 0.1 s is shorter than one 0.5 s step"),
    ("references", "--experiment.duration 1e-9", "is shorter than one 0.001 s step"),
    ("smc_step", "--duration 1e-9", "is shorter than one 0.001 s step"),
    ("grid", "--feasible.duration 1e-9 --converge-by 1e-9", "a feasible duration of 1e-09 s is shorter than one"),
    ("circle", "--torque-limit 2", "the motor limit 2 N m is not below the tyres' grip"),
    ("grid", "--torque-limit 2", "the motor limit 2 N m is not below the tyres' grip"),
    ("sweep", "--torque-limit 2", "the motor limit 2 N m is not below the tyres' grip"),
    ("circle", "--start 1e11,0,0", "a start's numbers must be within +-1e10"),
    ("circle", "--start -1,0,0", "is written --flag=VALUE (--start=-1,0,0)"),
    ("sweep", "--traces true --duration 500", "robot-steps would need about"),
    ("smc_step", "--out /proc/ddmr-mj", "cannot be written"),
    # numbers: sign, NaN, infinity, type
    ("circle", "--duration 0", "duration must be a positive"),
    ("circle", "--duration nan", "must be a finite number"),
    ("circle", "--speed inf", "must be a finite number"),
    ("circle", "--speed 0", "reference speed must be positive"),
    ("circle", "--turn-rate -1", "reference turn rate must be positive"),
    ("circle", "--timestep 0", "timestep must be a positive"),
    ("circle", "--seed 1.5", "seed must be a whole number"),
    ("circle", "--outer.alpha -1", "outer alpha must be a positive"),
    ("circle", "--outer.p 4", "outer p must be a positive odd integer"),
    ("circle", "--outer.p 3 --outer.q 5", "must exceed"),
    ("circle", "--inner.eta abc", "must be a number"),
    ("circle", "--disturbance.std -1", "disturbance std must be non-negative"),
    ("circle", "--disturbance.period 0", "disturbance period must be positive"),
    ("circle", "--torque-limit 0", "motor torque limit must be positive"),
    ("circle", "--torque-limit.grip-fraction 2", "grip fraction must be in"),
    ("circle", "--start 1,2", "a start is x,y,theta"),
    # names from registries
    ("circle", "--reference spiral", "unknown reference 'spiral'"),
    ("circle", "--outer nope", "unknown outer law 'nope'"),
    ("circle", "--inner nope", "unknown inner law 'nope'"),
    ("circle", "--inner.coriolis nope", "unknown Coriolis model 'nope'"),
    ("circle", "--disturbance.scaling foo", "unknown disturbance scaling 'foo'"),
    ("circle", "--wheel-shape cube", "wheel shape must be sphere or cylinder"),
    ("circle", "--feasible nope", "unknown feasible cascade 'nope'"),
    ("references", "--references nope", "unknown reference 'nope'"),
    # other experiments' own fields
    ("validate", "--torque-scale 0", "torque scale must be positive"),
    ("validate", "--duration -1", "duration must be a positive"),
    ("grid", "--distances -1", "grid distances must be positive"),
    ("grid", "--feasible.duration 10", "converge_by must be in"),
    ("grid", "--feasible gftsmc,smc", "the grid runs one feasible cascade"),
    ("smc_step", "--timesteps 0", "timesteps must be positive"),
    ("claims", "--inner.eta -1", "smc eta must be a positive"),
    ("circle", "--feasible.bounded.outer-p 3", "bounded outer p, q must be positive odd integers with p > q"),
    ("circle", "--feasible.bounded.inner-q 2", "bounded inner p, q must be positive odd integers"),
    ("grid", "--feasible.bounded.inner-alpha -1", "bounded inner alpha must be a positive number"),
    ("sweep", "--feasible.bounded.tracking-time 0", "bounded tracking time must be a positive number"),
    # the sweep
    ("sweep", "--seeds 0", "seeds must be a positive integer"),
    ("sweep", "--starts spiral", "unknown start design 'spiral'"),
    ("sweep", "--cascades paper,x", "unknown cascade 'x'"),
    ("sweep", "--plants nope", "unknown plant 'nope'"),
    ("sweep", "--paper-torque some", "unknown paper torque 'some'"),
    ("sweep", "--vary nope=1", "no config field 'nope'"),
    ("sweep", "--vary starts=paper,grid", "defines which runs the sweep has"),
    ("sweep", "--vary outer.alpha=5,5", "a value is given twice"),
    ("sweep", "--vary outer.alpha=1,x", "outer.alpha must be a number"),
    ("sweep", "--vary robot.model=nope.xml", "MJCF file not found"),
    ("sweep", "--model-error m=abc", "is not a number"),
    ("sweep", "--model-error q=0.1", "write NAME=FRACTION"),
    ("sweep", "--model-error m=-1", "the fraction must be finite and above -1"),
    ("sweep", "--model-error coriolis=nope", "unknown Coriolis model 'nope'"),
    ("sweep", "--contact.wheel-friction -1", "contact wheel friction must be a non-negative"),
    ("sweep", "--executor nope", "--executor 'nope'"),
    ("sweep", "--workers 0", "--workers must be an integer of at least 1"),
    ("sweep", "--batch-size 0", "--batch-size must be an integer of at least 1"),
    ("sweep", "--threads -1", "--threads must be an integer of at least 0"),
    ("sweep", "--resume {dir}", "no config.json there"),
    ("sweep", "--resume {dir} --seeds 3", "give no configuration flags"),
]


# Every field of every experiment's configuration, through its flag: a value of the wrong kind (and
# NaN for every number) gets the field's own one line. Text fields take a name from a registry or a
# file, each with its own message.
EXPERIMENT_CONFIGS = {
    "circle": ExperimentConfig,
    "claims": ExperimentConfig,
    "validate": ValidationConfig,
    "references": ReferencesConfig,
    "grid": GridConfig,
    "smc_step": SmcStepConfig,
    "sweep": SweepConfig,
    "scorecard": ScorecardConfig,
    "as_built": AsBuiltStudyConfig,
}
TEXT_VALUES = {  # the field's last name -> (a bad value, the fragment of its line; {path} is the field)
    "name": ("spiral", "unknown reference 'spiral'"),
    "model": ("nope.xml", "MJCF file not found"),
    "robots": ("ddmr,nope", "MJCF file not found: nope"),
    "scaling": ("foo", "unknown disturbance scaling 'foo'"),
    "coriolis": ("nope", "unknown Coriolis model 'nope'"),
    "analytic_coriolis": ("nope", "unknown Coriolis model 'nope'"),
    "paper_torque": ("some", "unknown paper torque 'some'"),
    "outer_law": ("nope", "unknown outer law 'nope'"),
    "integrator": ("verlet", "unknown integrator 'verlet'"),
    "wheel_shape": ("cube", "wheel shape must be sphere or cylinder"),
    "laws": ("nope", "unknown feasible cascade 'nope'"),
    "outer_laws": ("nope", "unknown outer law 'nope'"),
    "inner_laws": ("nope", "unknown inner law 'nope'"),
    "cascades": ("x", "unknown cascade 'x'"),
    "controllers": ("no_such_module:make", "importing 'no_such_module' failed: ModuleNotFoundError"),
    "controller_settings": ("mine:make.gain=2", "write SPEC.FIELD=VALUE for a controller given with --controller"),
    "compare": ("gftsmc,gftsmc", "--compare takes two different controllers A,B"),
    "plants": ("nope", "unknown plant 'nope'"),
    "vary": ("nope=1", "no config field 'nope'"),
    "references": ("nope", "unknown reference 'nope'"),
    "model_errors": ("q=0.1", "write NAME=FRACTION"),
    "wheels": ("a", "{path} takes 2 values, got 1"),
    "distances": ("1,x", "{path}[1] must be a number"),
    "heading_errors": ("1,x", "{path}[1] must be a number"),
    "timesteps": ("1,x", "{path}[1] must be a number"),
    "start": ("1,2", "{path} takes 3 values, got 2"),
    "solref": ("0.02", "{path} takes 2 values, got 1"),
    "solimp": ("0.9,0.95", "{path} takes 3 values, got 2"),
    "plan_window": ("3,1", "governor plan window must be LO,HI with LO < HI"),
    "paths": ("circle", "a path of yours is a CSV file"),  # the scorecard's (the sweep's is a yes/no)
    "starts": ("spiral", "unknown start design 'spiral'"),  # the sweep's start design (text)
    "realism": ("lab2", "unknown realism 'lab2'"),  # the validation's
    "level": ("lab2", "unknown realism 'lab2'"),  # --realism of the closed loops
    "estimator": ("kalman", "unknown estimator 'kalman'"),
    "drive": ("servo", "unknown drive 'servo'"),
    "back_emf": ("tacho", "unknown back-EMF compensation 'tacho'"),
    "tyre_contact": ("soft", "unknown tyre contact 'soft'"),
    "rates": ("100,x", "{path}[1] must be a number"),  # the as-built study's items
    "delays": ("0,x", "{path}[1] must be a number"),
    "encoder_ticks": ("1024,x", "{path}[1] must be a whole number"),
    "gyro_noise_scales": ("1,x", "{path}[1] must be a number"),
    "supply_shares": ("1,x", "{path}[1] must be a number"),
    "items": ("rate,speed", "unknown item 'speed'; choose from rate, delay, encoders, gyro, supply"),
}
NUMBER_VALUES = {  # a field's type -> bad values and their fragments
    float: [("abc", "{path} must be a number"), ("nan", "{path} must be a finite number")],
    int: [("1.5", "{path} must be a whole number")],
    bool: [("maybe", "{path} must be true or false")],
    tuple[tuple[float, ...], ...]: [("1,2", "a start is x,y,theta or x,y,theta,v,omega")],
}


def _bare(kind):
    """``float`` for ``float | None``, and so on."""
    args = [a for a in typing.get_args(kind) if a is not type(None)]
    return args[0] if type(None) in typing.get_args(kind) and len(args) == 1 else kind


def field_entries() -> list[tuple[str, str, str]]:
    entries = []
    for experiment, config_class in EXPERIMENT_CONFIGS.items():
        for leaf in leaves(config_class):
            kind, name = _bare(leaf.type), leaf.path.rpartition(".")[2]
            values = NUMBER_VALUES.get(kind) or [TEXT_VALUES[name]]
            flag = "--" + leaf.path.replace("_", "-")
            entries += [(experiment, f"{flag} {value}", fragment.format(path=leaf.path)) for value, fragment in values]
    return entries


CATALOGUE += field_entries()


def _robot_edits() -> dict:
    """Robots that are not a differential drive, in each way the adapter checks: file name -> edit of
    the shipped robot's MJCF text, or of its ``MjSpec``."""
    import mujoco

    def spec_edit(edit):
        def make(text):
            spec = mujoco.MjSpec.from_string(text)
            edit(spec)
            return spec.to_xml()

        return make

    def third_wheel(spec):
        body = spec.body("base").add_body(name="rear_wheel", pos=[-0.3, 0, 0])
        body.add_joint(name="rear_wheel", type=mujoco.mjtJoint.mjJNT_HINGE, axis=[0, 1, 0])
        body.add_geom(type=mujoco.mjtGeom.mjGEOM_SPHERE, size=[0.05, 0, 0], mass=0.1)
        spec.add_actuator(name="rear_wheel", target="rear_wheel", trntype=mujoco.mjtTrn.mjTRN_JOINT).set_to_motor()
        spec.delete(spec.key("home"))

    def other_body(spec):
        spec.body("left_wheel").add_body(name="hub", pos=[0, 0, 0]).add_geom(size=[0.01, 0, 0], mass=0.01)
        spec.body("hub").add_joint(name="hub", type=mujoco.mjtJoint.mjJNT_HINGE, axis=[0, 1, 0])
        spec.delete(spec.key("home"))

    return {
        "skewed.xml": spec_edit(lambda spec: setattr(spec.body("left_wheel"), "pos", [0.1, 0.5, 0.0])),
        "tilted.xml": spec_edit(lambda spec: setattr(spec.joint("left_wheel"), "axis", [0.2, 1.0, 0.0])),
        "samepoint.xml": spec_edit(lambda spec: setattr(spec.body("left_wheel"), "pos", [0.0, -0.5, 0.0])),
        "threewheels.xml": spec_edit(third_wheel),
        "fixedbase.xml": spec_edit(lambda spec: (spec.delete(spec.joint("base")), spec.delete(spec.key("home")))),
        "sliding.xml": spec_edit(lambda spec: setattr(spec.joint("left_wheel"), "type", mujoco.mjtJoint.mjJNT_SLIDE)),
        "zeromass.xml": lambda text: text.replace('<inertial mass="6"', '<inertial mass="0"'),
        "negativemass.xml": lambda text: text.replace('<inertial mass="0.5"', '<inertial mass="-0.5"', 1),
        "negativeinertia.xml": lambda text: text.replace('diaginertia="1.505 1.505 3"', 'diaginertia="1.505 1.505 -3"'),
    }


@pytest.fixture(scope="module")
def bad_files(tmp_path_factory):
    from ddmr_mj.mj.loading import models_dir

    folder = tmp_path_factory.mktemp("bad")
    for name, text in BAD_FILES.items():
        (folder / name).write_text(text)
    robot = (models_dir() / "ddmr" / "ddmr.xml").read_text()
    for name, edit in _robot_edits().items():
        edited = edit(robot)
        assert edited != robot, name
        (folder / name).write_text(edited)
    shipped = json.loads((models_dir() / "ddmr" / "as_built.json").read_text())
    profiles = {"noprofile": None, "badprofile": ("stall_torque_Nm", "strong"), "weakmotor": ("no_load_speed_rad_s", 0)}
    profiles["nosource"] = ("sources", {k: v for k, v in shipped["motor"]["sources"].items() if k != "gear"})
    loop = {"nocontrol": ("control", None), "badimu": ("imu", "gyro_bias_rad_s", float("nan"))}
    loop["fewticks"] = ("encoders", "ticks_per_revolution", 1.5)
    for name, change in {**profiles, **loop}.items():
        (folder / name).mkdir()
        (folder / name / "robot.xml").write_text(robot)
        if change is not None:
            profile = json.loads(json.dumps(shipped))
            if name in loop and change[1] is None:
                del profile[change[0]]
            elif name in loop:
                profile[change[0]][change[1]] = change[2]
            else:
                profile["motor"][change[0]] = change[1]
            (folder / name / "as_built.json").write_text(json.dumps(profile))
    return folder


@pytest.mark.parametrize("experiment, arguments, fragment", CATALOGUE, ids=[f"{e} {a}" for e, a, _ in CATALOGUE])
def test_a_bad_input_gets_one_line_and_exit_status_2(experiment, arguments, fragment, bad_files, tmp_path, capsys):
    argv = arguments.format(dir=bad_files).split()
    if "--out" not in argv:
        argv += ["--out", str(tmp_path / "out")]
    main = importlib.import_module(f"experiments.{experiment}").main
    status = run_main(main, argv)
    error = capsys.readouterr().err.strip().splitlines()
    assert status == 2, error
    assert len(error) == 1 and error[0].startswith("error: ") and fragment in error[0], error
    assert not (tmp_path / "out").exists() or not any((tmp_path / "out").iterdir())  # nothing written


def test_the_catalogue_says_how_many_entries_it_holds(capsys):
    experiments = sorted({experiment for experiment, _, _ in CATALOGUE})
    with capsys.disabled():
        print(f"\nbad-input catalogue: {len(CATALOGUE)} entries over {', '.join(experiments)}")
    assert len(CATALOGUE) >= 300 and len(experiments) == 10
