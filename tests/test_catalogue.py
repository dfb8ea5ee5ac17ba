"""A catalogue of bad inputs, one table: each gets one line naming the problem, exit status 2, and no folder.

Every entry runs a command line in this process through the experiments' own wrapper
(:func:`ddmr_mj.cli.run_main`); all of them fail before any simulation, so the whole table takes
seconds. The last test prints how many entries ran.
"""

import importlib

import pytest

from ddmr_mj.cli import run_main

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
    ("circle", "--wheels a,b", "no joint named 'a'"),
    ("circle", "--model turtlebot3_burger", "no joint named 'right_wheel'"),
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
    # renderer
    ("circle", "--renderer nope", "unknown renderer 'nope'"),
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


@pytest.fixture(scope="module")
def bad_files(tmp_path_factory):
    folder = tmp_path_factory.mktemp("bad")
    for name, text in BAD_FILES.items():
        (folder / name).write_text(text)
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
    assert len(CATALOGUE) >= 60 and len(experiments) == 8
