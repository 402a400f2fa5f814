"""LIDEA for LeRobot: filter-and-fill 3D alignment, transitive DINOv3 distillation and a RISE-2-style policy.

Importing this package registers everything LeRobot's CLIs look up by type name: the ``lidea`` policy config,
the ``lidea_*`` processor steps, the ``lidea_tabletop`` env, and the ``flexiv_rizon4`` robot and its
teleoperators. It also backports LeRobot 0.7's column-pruned action-chunk query into LeRobot 0.6.x
(:mod:`lerobot_lidea.dataset.lerobot_backports`).
"""

__version__ = "0.1.0"

from lerobot_lidea import processors  # noqa: E402,F401  (registers lidea_* processor steps)
from lerobot_lidea.dataset import lerobot_backports  # noqa: E402
from lerobot_lidea.policy import configuration_lidea  # noqa: E402,F401  (registers --policy.type=lidea)
from lerobot_lidea.robot import (
    config_flexiv_rizon4,  # noqa: E402,F401  (registers --robot.type=flexiv_rizon4)
    teleop,  # noqa: E402,F401  (registers the arm's teleoperators)
)
from lerobot_lidea.sim import env_config  # noqa: E402,F401  (registers --env.type=lidea_tabletop)

lerobot_backports.install()
