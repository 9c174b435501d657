"""
The objectives' PlanOptions codes, without the planner's numerics (issue 15).

``pr_robot_planner.ros_io`` imports the planners (and so numba: ~1-4 s of start-up); the
launcher and the controller need only these names ⇄ codes, so they live here.
"""

from __future__ import annotations

from pr_robot_model.params import DIRECT_OBJECTIVES as DIRECT_NAMES
from pr_robot_model.params import OBJECTIVES
from pr_robot_msgs.msg import PlanOptions

#: Objective names (``pr_robot_model.params.OBJECTIVES``) ⇄ PlanOptions constants
#: (``OBJECTIVE_<NAME>``).
OBJECTIVE_CODES = {name: int(getattr(PlanOptions, 'OBJECTIVE_' + name.upper()))
                   for name in OBJECTIVES}
OBJECTIVE_NAMES = {code: name for name, code in OBJECTIVE_CODES.items()}
#: PlanOptions.objective values a request may carry (0 = the planner's default).
SUPPORTED_OBJECTIVES = (PlanOptions.OBJECTIVE_DEFAULT, *OBJECTIVE_NAMES)
#: The codes of the direct objectives (no stage 1).
DIRECT_OBJECTIVES = tuple(OBJECTIVE_CODES[name] for name in DIRECT_NAMES)
