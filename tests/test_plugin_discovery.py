"""LeRobot finds every LIDEA type through its own plugin discovery, with no extra flag."""

import importlib.metadata
import subprocess
import sys

from lerobot.configs.policies import PreTrainedConfig
from lerobot.envs.configs import EnvConfig
from lerobot.robots.config import RobotConfig
from lerobot.utils.import_utils import register_third_party_plugins


def test_distribution_name_has_the_raw_lerobot_policy_prefix():
    # LeRobot matches the raw METADATA Name (not the normalised one) against "lerobot_policy_".
    assert importlib.metadata.distribution("lerobot_policy_lidea").metadata["Name"] == "lerobot_policy_lidea"


def test_discovery_registers_policy_env_and_robot_types_in_a_fresh_interpreter():
    # A fresh interpreter: nothing of ours is imported until LeRobot's discovery runs.
    code = (
        "import sys\n"
        "from lerobot.utils.import_utils import register_third_party_plugins\n"
        "from lerobot.configs.policies import PreTrainedConfig\n"
        "from lerobot.envs.configs import EnvConfig\n"
        "from lerobot.robots.config import RobotConfig\n"
        "assert 'lerobot_lidea' not in sys.modules\n"
        "register_third_party_plugins()\n"
        "print(PreTrainedConfig.get_choice_class('lidea').__name__)\n"
        "print(EnvConfig.get_choice_class('lidea_tabletop').__name__)\n"
        "print(RobotConfig.get_choice_class('flexiv_rizon4').__name__)\n"
        # start-up cost: discovery must not load what only some commands need (benchmarks/bench_import.py)
        "heavy = ('trimesh', 'pytorch_kinematics', 'mujoco', 'open3d', 'yourdfpy')\n"
        "assert not [m for m in heavy if m in sys.modules], [m for m in heavy if m in sys.modules]\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stderr[-3000:]
    assert out.stdout.split() == ["LideaConfig", "LideaTabletopEnvConfig", "FlexivRizon4Config"]


def test_policy_class_and_processor_factory_resolve_through_lerobot_factory():
    register_third_party_plugins()
    from lerobot.policies.factory import get_policy_class, make_policy_config

    config = make_policy_config("lidea", device="cpu", push_to_hub=False)
    assert type(config) is PreTrainedConfig.get_choice_class("lidea")
    assert get_policy_class("lidea").name == "lidea"
    assert EnvConfig.get_choice_class("lidea_tabletop") is not None
    assert RobotConfig.get_choice_class("flexiv_rizon4") is not None
