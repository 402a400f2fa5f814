"""LeRobot processor steps of LIDEA (importing this package registers them with ``ProcessorStepRegistry``)."""

from lerobot_lidea.processors.filter_and_fill import FilterAndFillProcessorStep as FilterAndFillProcessorStep
from lerobot_lidea.processors.raw_arm_observation import RawArmObservationStep as RawArmObservationStep
