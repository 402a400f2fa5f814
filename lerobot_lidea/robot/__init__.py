"""The Flexiv Rizon 4 + Robotiq 2F-85 + RealSense D415 as a LeRobot robot (``--robot.type=flexiv_rizon4``).

``config_flexiv_rizon4`` registers the robot config, ``flexiv_rizon4`` holds the ``Robot`` (found by LeRobot
as the sibling module of the config), ``teleop`` registers this arm's teleoperators. The policy maps its live
observations onto the data contract with the generic ``lidea_raw_arm_observation`` step
(:mod:`lerobot_lidea.processors.raw_arm_observation`), whose default layout is this arm's.
"""
