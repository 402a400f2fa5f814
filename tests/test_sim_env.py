"""The tabletop env: gym API, seeding, camera model, and the LeRobot observation mapping."""

import numpy as np
import pytest

from lerobot_lidea.dataset import contract
from lerobot_lidea.geometry import depth_to_points
from lerobot_lidea.sim.camera import D415_MAX_DEPTH_M
from lerobot_lidea.sim.env import DEPTH_KEY, LideaTabletopEnv

WIDTH, HEIGHT = 80, 60


@pytest.fixture(scope="module")
def env():
    env = LideaTabletopEnv(
        task="stack", observation_width=WIDTH, observation_height=HEIGHT, depth_noise=False
    )
    yield env
    env.close()


def _flatten(observation: dict) -> dict:
    flat = {k: v for k, v in observation.items() if k != "pixels"}
    flat.update({f"pixels/{k}": v for k, v in observation.get("pixels", {}).items()})
    return flat


def test_reset_step_render_follow_the_spaces(env):
    observation, info = env.reset(seed=0)
    assert env.observation_space.contains(observation)
    assert info["is_success"] is False and info["stages"].tolist() == [False, False]
    action = observation["agent_pos"].copy()
    action[2] += 0.02  # 2 cm up
    observation, reward, terminated, truncated, info = env.step(action)
    assert env.observation_space.contains(observation)
    assert reward == 0.0 and not terminated and not truncated
    observation, *_ = env.step(action)  # the servos settle within a second control period
    assert observation["agent_pos"][2] == pytest.approx(action[2], abs=0.003)
    frame = env.render()
    assert frame.shape == (HEIGHT, WIDTH, 3) and frame.dtype == np.uint8
    assert env.metadata["render_fps"] == contract.DEFAULT_FPS
    assert env.task == "stack" and "block" in env.task_description
    assert env._max_episode_steps == 160


def test_same_seed_reproduces_exactly_and_other_seeds_differ(env):
    def rollout(seed):
        observation, _ = env.reset(seed=seed)
        observations = [_flatten(observation)]
        for dz in (0.01, 0.02):
            action = observation["agent_pos"].copy()
            action[2] += dz
            observation, *_ = env.step(action)
            observations.append(_flatten(observation))
        return observations

    first, second, other = rollout(7), rollout(7), rollout(8)
    for a, b in zip(first, second, strict=True):
        for key in a:
            np.testing.assert_array_equal(a[key], b[key], err_msg=key)
    assert not np.array_equal(first[0]["pixels/front"], other[0]["pixels/front"])


def test_rendered_depth_unprojects_onto_the_table_plane(env):
    """K, T_base_cam and the depth agree: the visible table top unprojects to z = 0 in the base frame."""
    env.reset(seed=1)
    frame = env.sim.render(depth=True, hand_mask=False)
    table_pixels = env.sim.render_geom_mask(np.array([env.sim.table_geom]))
    points = depth_to_points(frame["depth"] * table_pixels, env.sim.camera.K, env.sim.camera.T_base_cam)
    assert len(points) > 0.2 * WIDTH * HEIGHT
    # All but the table's side faces (seen at its edges) lie on the top surface.
    assert np.quantile(np.abs(points[:, 2]), 0.95) < 1e-3


def test_camera_projection_matches_the_rendered_object(env):
    env.reset(seed=2)
    sim = env.sim
    geom = sim.model.geom("cube_base/geom").id
    pixels = np.argwhere(sim.render_geom_mask(np.array([geom])))  # (v, u)
    top_center = sim.data.geom_xpos[geom] + [0, 0, sim.model.geom_size[geom][2]]
    u, v = sim.camera.project(top_center[None])[0]
    assert pixels[:, 1].min() - 1 <= u <= pixels[:, 1].max() + 1
    assert pixels[:, 0].min() - 1 <= v <= pixels[:, 0].max() + 1


def test_depth_noise_adds_d415_like_noise_and_holes(env):
    clean_mm = env.reset(seed=0)[0][DEPTH_KEY][0]
    noisy_env = LideaTabletopEnv(
        task="stack", observation_width=WIDTH, observation_height=HEIGHT, depth_noise=True
    )
    try:
        noisy_mm = noisy_env.reset(seed=0)[0][DEPTH_KEY][0]
    finally:
        noisy_env.close()
    assert noisy_mm.dtype == np.float32 and noisy_mm.shape == (HEIGHT, WIDTH)
    in_range = (clean_mm > 0) & (clean_mm < 1000 * D415_MAX_DEPTH_M)
    assert (noisy_mm[clean_mm > 1000 * D415_MAX_DEPTH_M] == 0).all()  # beyond the D415's range: no depth
    new_holes = (noisy_mm == 0) & in_range
    assert 0.005 < new_holes.sum() / in_range.sum() < 0.15
    both = (noisy_mm > 0) & (clean_mm > 0)
    error_mm = np.abs(noisy_mm[both] - clean_mm[both])
    assert 0.0 < np.median(error_mm) < 5.0  # ~1 mm sigma at 1 m, growing with z^2
    assert 300 < np.median(clean_mm[clean_mm > 0]) < 3000  # millimetres


def test_bad_action_is_rejected(env):
    env.reset(seed=0)
    with pytest.raises(ValueError, match="TCP vector"):
        env.step(np.zeros(7))


def test_lerobot_make_env_maps_observations_to_contract_keys():
    from lerobot.envs.factory import make_env, make_env_config
    from lerobot.envs.utils import env_to_policy_features, preprocess_observation

    import lerobot_lidea  # noqa: F401  (registers the env type)

    cfg = make_env_config(
        "lidea_tabletop", task="close_lid", observation_width=WIDTH, observation_height=HEIGHT
    )
    vector_env = make_env(cfg, n_envs=1)["lidea_tabletop"][0]
    try:
        observation, _ = vector_env.reset(seed=[0])
        batch = preprocess_observation(observation)
        camera = contract.DEFAULT_CAMERA
        expected = {
            contract.rgb_key(camera): (1, 3, HEIGHT, WIDTH),
            contract.depth_key(camera): (1, 1, HEIGHT, WIDTH),
            contract.hand_mask_key(camera): (1, 1, HEIGHT, WIDTH),
            contract.intrinsics_key(camera): (1, 9),
            contract.extrinsics_key(camera): (1, 16),
            contract.STATE_KEY: (1, contract.STATE_DIM),
            contract.JOINTS_KEY: (1, contract.NUM_JOINTS),
            contract.HAND_KEYPOINTS_KEY: (1, 3 * contract.NUM_HAND_KEYPOINTS),
            contract.EMBODIMENT_KEY: (1, 1),
        }
        assert {k: tuple(v.shape) for k, v in batch.items()} == expected
        assert batch[contract.depth_key(camera)].max() > 100  # millimetres, not metres
        policy_features = env_to_policy_features(cfg)
        assert set(policy_features) == set(expected) | {contract.ACTION_KEY}
        assert policy_features[contract.depth_key(camera)].shape == (1, HEIGHT, WIDTH)
        assert vector_env.call("_max_episode_steps")[0] == 160
        assert vector_env.call("task_description")[0] == "Close the laptop lid."
    finally:
        vector_env.close()
