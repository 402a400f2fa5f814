"""Precomputed dense features: the cache reproduces the live encoder output and training batches read it."""

import json

import pytest
import torch
from contract_fixtures import make_demo_dataset
from lerobot.datasets.lerobot_dataset import LeRobotDataset
from lerobot.processor import TransitionKey
from lerobot.processor.converters import batch_to_transition

from lerobot_lidea.dataset import contract
from lerobot_lidea.policy.configuration_lidea import LideaConfig
from lerobot_lidea.policy.dense_features_step import dense_features_key
from lerobot_lidea.policy.feature_cache import META_FILE, precompute_dense_features
from lerobot_lidea.policy.processor_lidea import make_dense_features_step

TINY = {"hidden_size": 32, "num_hidden_layers": 1, "num_attention_heads": 2, "intermediate_size": 64}


def _config(**changes) -> LideaConfig:
    return LideaConfig(
        device="cpu",
        push_to_hub=False,
        vision_backbone="random-init",
        random_vision_config={**TINY, "num_register_tokens": 4, "patch_size": 16},
        image_size=(32, 48),
        **changes,
    )


@pytest.fixture(scope="module")
def dataset(tmp_path_factory) -> LeRobotDataset:
    return make_demo_dataset(tmp_path_factory.mktemp("cache") / "demos", frames_per_episode=2)


def _observation_of(dataset: LeRobotDataset, rows: list[int]) -> dict:
    return torch.utils.data.default_collate([dataset[i] for i in rows])


def test_cached_features_equal_live_features_and_are_used_for_training_batches(dataset, tmp_path):
    live_step = make_dense_features_step(_config(), training=False)
    cache_dir = precompute_dense_features(
        LeRobotDataset(dataset.repo_id, root=dataset.root), live_step, tmp_path / "c"
    )
    meta = json.loads((cache_dir / META_FILE).read_text())
    assert meta["num_frames"] == 4 and meta["grid_hw"] == [2, 3]
    assert not (tmp_path / "c.partial").exists()

    batch = _observation_of(dataset, [3, 0])
    live = live_step(batch_to_transition(batch))[TransitionKey.OBSERVATION][dense_features_key()]
    # no colour jitter: a jittered sample is encoded live (by design), which would make this test depend on
    # the global random state left by earlier tests
    cached_step = make_dense_features_step(_config(dense_feature_cache=str(cache_dir), color_jitter_p=0.0))
    # the cache is keyed by the dataset's global frame index (complementary data); zeroing the encoder would
    # change any live output
    with torch.no_grad():
        cached_step.encoder.robot_encoder.model.embeddings.patch_embeddings.weight.zero_()
    cached = cached_step(batch_to_transition(batch))[TransitionKey.OBSERVATION][dense_features_key()]
    torch.testing.assert_close(cached, live, atol=2e-3, rtol=2e-3)  # float16 storage
    # deployment observations carry no index: encoded live
    no_index = {k: v for k, v in batch.items() if k != "index"}
    deployed = cached_step(batch_to_transition(no_index))[TransitionKey.OBSERVATION][dense_features_key()]
    assert not torch.allclose(deployed, live, atol=1e-2)


def test_cache_built_for_other_encoders_is_rejected(dataset, tmp_path):
    cache_dir = precompute_dense_features(
        LeRobotDataset(dataset.repo_id, root=dataset.root),
        make_dense_features_step(_config()),
        tmp_path / "c",
    )
    mismatched = make_dense_features_step(_config(dense_feature_cache=str(cache_dir), random_vision_seed=5))
    with pytest.raises(ValueError, match="random_vision_seed"):
        mismatched(batch_to_transition(_observation_of(dataset, [0])))
    with pytest.raises(FileExistsError):
        precompute_dense_features(dataset, make_dense_features_step(_config()), cache_dir)


def test_colour_jitter_applies_to_labelled_batches_only(dataset):
    step = make_dense_features_step(_config(color_jitter_p=1.0))
    batch = _observation_of(dataset, [0, 1])
    observation_only = {k: v for k, v in batch.items() if k != "action"}
    plain = make_dense_features_step(_config(), training=False)
    reference = plain(batch_to_transition(observation_only))[TransitionKey.OBSERVATION][dense_features_key()]
    deployed = step(batch_to_transition(observation_only))[TransitionKey.OBSERVATION][dense_features_key()]
    torch.testing.assert_close(deployed, reference)
    torch.manual_seed(0)
    trained = step(batch_to_transition(batch))[TransitionKey.OBSERVATION][dense_features_key()]
    assert not torch.allclose(trained, reference, atol=1e-3)
    assert batch[contract.rgb_key()].shape[0] == 2
