"""Tasks: parameters in, per-time-step costs out.  ``TBall`` lives in :mod:`pi2cma.tasks.tball`
(it needs the ``mujoco`` extra, imported only when a rollout runs)."""

from .base import RolloutResult, Task
from .reaching import ReachingArm
from .schedules import Schedule, constant, paper_reaching_schedule, switch
from .viapoint import ViaPoint, ViaPointArm

__all__ = [
    "ReachingArm",
    "RolloutResult",
    "Schedule",
    "Task",
    "ViaPoint",
    "ViaPointArm",
    "constant",
    "paper_reaching_schedule",
    "switch",
]
