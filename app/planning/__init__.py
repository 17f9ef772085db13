"""The shared planner: pure geometry (numpy, scipy, shapely); no torch, camera or robot.

from app.planning import PlannerConfig, plan, toolpath_to_urscript
toolpath = plan(points_base_m, normal, PlannerConfig(pass_depths_m=(0.0, 0.0005)))
program = toolpath_to_urscript(toolpath, tcp_pose, payload_kg=1.2)
"""

from app.planning.config import PlannerConfig
from app.planning.planner import plan
from app.planning.toolpath import Toolpath
from app.planning.urscript import check_urscript, toolpath_to_urscript
from app.planning.validate import require_valid_geometry, validate_geometry

__all__ = [
    "PlannerConfig",
    "Toolpath",
    "check_urscript",
    "plan",
    "require_valid_geometry",
    "toolpath_to_urscript",
    "validate_geometry",
]
