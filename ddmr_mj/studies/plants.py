"""The plants the studies run the robot on, built in one place.

Every study that puts the robot on both plants (the circle experiment's paper and feasible runs,
the grid, the references, the sweep) builds them here, so that "the MuJoCo plant" and "the
analytic plant" mean the same thing in every report: MuJoCo stepping the robot file, and the
*extended* analytic model of the same file (:class:`~ddmr_mj.core.analytic.AnalyticPlant` with
the file's joint terms, its tyres' scrub and its castors' drag; ``docs/paper-notes.md`` and
``ddmr_mj.mj.analysis.extended_terms``). The validation's analytic variants and the bench's
measurements build theirs on purpose, each as it states.
"""

from __future__ import annotations

from ddmr_mj.core.analytic import AnalyticPlant
from ddmr_mj.core.errors import DdmrError
from ddmr_mj.mj.batch import RolloutPlant
from ddmr_mj.mj.plant import MujocoPlant
from ddmr_mj.mj.robot import RobotModel

NO_CONTACT_TERMS = (None, ())  # (tyre scrub, castor drags) of a robot with neither


def make_plant(
    plant: str,
    robot: RobotModel,
    batch_size: int,
    *,
    coriolis: str = "derived",
    contact_terms: tuple = NO_CONTACT_TERMS,
    rollout: bool = False,
    nthread: int = 1,
    motor=None,
):
    """The plant ``plant`` of ``robot`` for ``batch_size`` robots.

    Args:
        plant: "mujoco": the robot file in MuJoCo, a
            :class:`~ddmr_mj.mj.plant.MujocoPlant` (one ``MjData`` a robot, stepped in turn), or
            where ``rollout`` a :class:`~ddmr_mj.mj.batch.RolloutPlant` on ``nthread`` threads (the
            robot must then be loaded with the warm start off, as the sweep's are); "analytic": the
            extended analytic model, the Lagrange model with ``coriolis`` and the robot file's joint
            terms, tyre scrub and castor drags.
        contact_terms: (tyre scrub, castor drags) of the robot, from
            :func:`~ddmr_mj.mj.analysis.extended_terms` (computed once by the caller: it settles the
            robot in MuJoCo).
    """
    if plant == "mujoco":
        if rollout:
            return RolloutPlant(robot, batch_size=batch_size, nthread=nthread)
        return MujocoPlant(robot, batch_size=batch_size)
    if plant == "analytic":
        scrub, castors = contact_terms
        return AnalyticPlant(
            robot.params,
            timestep=robot.timestep,
            batch_size=batch_size,
            coriolis=coriolis,
            joint_terms=robot.joint_terms,  # the file's damping, friction loss, armature and limits
            scrub=scrub,
            castors=castors,
            motor=motor,
        )
    raise DdmrError(f"unknown plant {plant!r}; choose one of mujoco, analytic")
