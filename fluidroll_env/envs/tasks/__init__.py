"""The tasks, one file each: what the robot is asked to do (see `base.Task`).

=============  =====================  =========  ===============================================
task           id                     episode    goal
=============  =====================  =========  ===============================================
``distance``   ``FluidRoll-v0``       4 s        roll as far as possible (the paper's question)
``speed``      ``FluidRollSpeed-v0``  10 s       hold a target speed that changes once
``goal``       ``FluidRollGoal-v0``   10 s       roll to a target 2–10 m away and stop there
``pit``        ``FluidRollPit-v0``    10 s       get out of a well too steep to climb (by pumping)
``hill``       ``FluidRollHill-v0``   10 s       roll over a steep hill to a goal beyond it
``prototype``  ``FluidRollPrototype-v0``  4 s    the distance task with a DC motor, latency, sensors
                                                 and ±10 % physics (docs/prototype.md)
=============  =====================  =========  ===============================================

The pit and hill tasks make their own terrain (`ground` holds what they share).

The registry (`fluidroll_env.envs.registry`) maps task names and env ids to them.
"""

from .base import COMMON_METRICS, ENERGY_METRICS, Metric, Robots, Task
from .distance import DistanceTask
from .goal import GoalTask
from .hill import HillTask
from .pit import PitTask
from .prototype import PrototypeTask
from .speed import SpeedTask

__all__ = ["Task", "Robots", "Metric", "COMMON_METRICS", "ENERGY_METRICS", "DistanceTask", "SpeedTask", "GoalTask",
           "PitTask", "HillTask", "PrototypeTask"]
