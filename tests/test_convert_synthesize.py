"""Pseudo-robot synthesis: IK, robot rendering, inpainting, stage-1 HPP sequences -> pairs, stage 2."""

import json

import cv2
import numpy as np
import pytest
from contract_fixtures import FIXTURE_TASK, make_demo_dataset
from fixtures_datasets import assert_contract_valid, read_episodes

from lerobot_lidea.convert import hpp_layout
from lerobot_lidea.convert.cli import main as convert_main
from lerobot_lidea.convert.cli_synthesize import synthesize
from lerobot_lidea.convert.ik import ArmIK
from lerobot_lidea.convert.inpaint import OpenCVInpainter, PythonInpainterConfig
from lerobot_lidea.convert.placement import PlacementConfig
from lerobot_lidea.convert.render_robot import RobotRenderer, composite
from lerobot_lidea.convert.synthesis_config import SynthesizeConfig
from lerobot_lidea.dataset import contract
from lerobot_lidea.dataset.contract import HOME_JOINTS_RAD
from lerobot_lidea.geometry.camera import project_points
from lerobot_lidea.geometry.hand_fit import fit_gripper_to_hand_sequence
from lerobot_lidea.geometry.robot_model import robotiq_knuckle_angle
from lerobot_lidea.sim.camera import D415Config, d415_camera

DEMOS_REPO = "local/lidea_fixture"
REPO = "local/test"


class ConstantInpainter:
    """A plug-in inpainter (``--inpainter.type=python --inpainter.target=...``): fills with one colour."""

    def __init__(self, value: str = "7"):
        self.value = int(value)

    def __call__(self, frames, masks):
        return [
            np.where(mask[..., None], np.uint8(self.value), frame)
            for frame, mask in zip(frames, masks, strict=True)
        ]


def test_inpainters():
    image = np.full((40, 40, 3), 120, np.uint8)
    image[15:25, 15:25] = (255, 0, 0)
    mask = np.zeros((40, 40), bool)
    mask[15:25, 15:25] = True
    [filled] = OpenCVInpainter("telea", radius_px=3, dilation_px=2)([image], [mask])
    np.testing.assert_allclose(filled[15:25, 15:25], 120, atol=3)  # the red square is gone
    np.testing.assert_array_equal(filled[:10], image[:10])
    plugin = PythonInpainterConfig(target="test_convert_synthesize:ConstantInpainter", kwargs={"value": "9"})
    [constant] = plugin.make()([image], [mask])
    assert (constant[10:30, 15:25] == 9).all() and (constant[:10] == 120).all()  # dilated by 5 px
    with pytest.raises(ValueError, match="module.path:ClassName"):
        PythonInpainterConfig(target="no_class").make()


def test_ik_and_rendering_agree_with_kinematics():
    ik = ArmIK()
    rng = np.random.default_rng(0)
    joints = [HOME_JOINTS_RAD + rng.uniform(-0.3, 0.3, 7) for _ in range(3)]
    targets = np.stack([ik.forward(q) for q in joints])
    for result, target in zip(ik.solve_sequence(targets), targets, strict=True):
        assert result.position_error_m < 1e-3 and result.rotation_error_rad < 1e-2
        np.testing.assert_allclose(ik.forward(result.joints)[:3, 3], target[:3, 3], atol=1e-3)
    camera = d415_camera(D415Config(width=160, height=120))
    renderer = RobotRenderer()
    render = renderer.render(HOME_JOINTS_RAD, 0.04, camera.K, camera.T_base_cam, 120, 160)
    T_base_tcp = ik.forward(HOME_JOINTS_RAD)
    inside_gripper_base = T_base_tcp[:3, 3] - 0.09 * T_base_tcp[:3, 2]  # centre of the gripper body
    point_cam = (inside_gripper_base - camera.T_base_cam[:3, 3]) @ camera.T_base_cam[:3, :3]
    u, v = np.round(project_points(point_cam[None], camera.K)[0]).astype(int)
    assert render.mask[v, u]
    assert point_cam[2] - 0.15 < render.depth_m[v, u] < point_cam[2]  # metric z of a surface in front of it
    assert 0.01 < render.mask.mean() < 0.6 and not render.depth_m[~render.mask].any()
    background = np.zeros((120, 160, 3), np.uint8)
    image, visible = composite(background, render, scene_depth_m=np.full((120, 160), 0.3, np.float32))
    assert not visible.any() and not image.any()  # a wall 0.3 m from the camera hides the whole robot
    renderer.close()
    assert robotiq_knuckle_angle(0.085) < 0.05 and robotiq_knuckle_angle(0.0) == pytest.approx(0.8)


@pytest.fixture(scope="module")
def demos(tmp_path_factory):
    base = tmp_path_factory.mktemp("synthesis")
    make_demo_dataset(base / "demos", repo_id=DEMOS_REPO, frames_per_episode=3)  # robot ep 0, human ep 1
    return base


def test_stage1_hpp_then_pairs(demos):
    hpp = demos / "hpp"
    config = SynthesizeConfig(
        stage=1,
        src=demos / "demos",
        src_repo_id=DEMOS_REPO,
        root=hpp,
        placement=PlacementConfig(mode="dataset"),
    )
    summary = synthesize(config)
    assert [s.reason for s in summary.skipped] == ["not a human episode"]
    manifest = json.loads((hpp / hpp_layout.MANIFEST_FILE).read_text())
    [sequence_id] = manifest["sequences"]
    sequence = hpp / hpp_layout.SEQUENCES_DIR / sequence_id
    annotations = dict(np.load(sequence / hpp_layout.ANNOTATIONS_FILE))
    [human_episode] = [
        e for e in read_episodes(demos / "demos", DEMOS_REPO) if e[contract.EMBODIMENT_KEY][0] == 1
    ]
    T_base_cam = human_episode[contract.extrinsics_key()][0].reshape(4, 4)
    keypoints_cam = (
        human_episode[contract.HAND_KEYPOINTS_KEY].reshape(-1, 21, 3) - T_base_cam[:3, 3]
    ) @ T_base_cam[:3, :3]
    np.testing.assert_allclose(annotations["hand_keypoints_cam"], keypoints_cam, atol=1e-5)
    T_cam_tcp, widths = fit_gripper_to_hand_sequence(keypoints_cam, smoothing=1.0)
    np.testing.assert_allclose(annotations["T_cam_tcp"], T_cam_tcp, atol=1e-6)
    np.testing.assert_allclose(annotations["gripper_width"], widths, atol=1e-6)
    ik = ArmIK()
    for t in range(3):  # the rendered arm holds the gripper where the hand was
        T_base_tcp = np.linalg.inv(annotations["T_cam_base"][t]) @ annotations["T_cam_tcp"][t]
        np.testing.assert_allclose(ik.forward(annotations["joints"][t])[:3, 3], T_base_tcp[:3, 3], atol=0.01)
        human = cv2.cvtColor(cv2.imread(str(sequence / "human" / f"{t:06d}.jpg")), cv2.COLOR_BGR2RGB)
        pseudo = cv2.cvtColor(cv2.imread(str(sequence / "pseudo_robot" / f"{t:06d}.png")), cv2.COLOR_BGR2RGB)
        robot_mask = cv2.imread(str(sequence / "robot_mask" / f"{t:06d}.png"), cv2.IMREAD_UNCHANGED) > 0
        hand_mask = human_episode[contract.hand_mask_key()][t][..., 0] > 0.5
        edited = robot_mask | cv2.dilate(hand_mask.astype(np.uint8), np.ones((11, 11), np.uint8)).astype(bool)
        assert robot_mask.any()
        source = human_episode[contract.rgb_key()][t]
        np.testing.assert_array_equal(pseudo[~edited], (source[~edited] * 255).round().astype(np.uint8))
        assert np.abs(pseudo[robot_mask].astype(int) - source[robot_mask] * 255).mean() > 20
        assert np.abs(human.astype(int) - source * 255).mean() < 8  # I_H is the source frame (JPEG)
        x_min, y_min, x_max, y_max = annotations["roi_box"][t]
        tips = project_points(keypoints_cam[t, [4, 8]], annotations["K"][t])
        assert ((tips >= [x_min, y_min]) & (tips <= [x_max, y_max])).all()
    pairs = demos / "pairs1"
    convert_main(
        [
            "hpp",
            f"--src={hpp}",
            f"--root={pairs}",
            f"--repo_id={REPO}",
            "--image_height=48",
            "--image_width=64",
        ]
    )
    assert_contract_valid(pairs, REPO)
    [episode] = read_episodes(pairs, REPO)
    np.testing.assert_allclose(episode[contract.ROI_BOX_KEY], annotations["roi_box"], atol=1e-4)
    assert episode["task"] == [FIXTURE_TASK] * 3


def test_hpp_bad_annotations(demos, capsys):
    hpp = demos / "hpp_bad"
    synthesize(
        SynthesizeConfig(
            stage=1,
            src=demos / "demos",
            src_repo_id=DEMOS_REPO,
            root=hpp,
            placement=PlacementConfig(mode="dataset"),
        )
    )
    [sequence] = (hpp / hpp_layout.SEQUENCES_DIR).iterdir()
    annotations_path = sequence / hpp_layout.ANNOTATIONS_FILE
    annotations = dict(np.load(annotations_path))
    annotations["roi_box"][1, 2] = np.nan
    (annotations_path).unlink()  # hard link shared with the work dir: replace, do not write through
    np.savez(annotations_path, **annotations)
    (sequence / "pseudo_robot" / "000002.png").unlink()
    convert_main(
        ["hpp", f"--src={hpp}", f"--root={demos / 'pairs_bad'}", f"--repo_id={REPO}", "--min_frames=1"]
    )
    report = capsys.readouterr().out
    assert f"{annotations_path}: roi_box[1]: contains NaN" in report
    assert (
        f"{sequence / 'pseudo_robot' / '000002.png'}: observation.images.pseudo_robot: file is missing"
        in report
    )
    assert len(read_episodes(demos / "pairs_bad", REPO)[0]["frame_index"]) == 1


def test_stage2_pairs(demos):
    root = demos / "pairs2"
    synthesize(
        SynthesizeConfig(
            stage=2,
            src=demos / "demos",
            src_repo_id=DEMOS_REPO,
            root=root,
            repo_id=REPO,
            image_height=48,
            image_width=64,
        )
    )
    assert_contract_valid(root, REPO)
    [episode] = read_episodes(root, REPO)
    [robot_episode] = [
        e for e in read_episodes(demos / "demos", DEMOS_REPO) if e[contract.EMBODIMENT_KEY][0] == 0
    ]
    np.testing.assert_allclose(
        episode[contract.PAIR_ROBOT_KEY], robot_episode[contract.rgb_key()], atol=1 / 255
    )
    changed = (
        np.abs(episode[contract.PAIR_PSEUDO_ROBOT_KEY] - episode[contract.PAIR_ROBOT_KEY]).max(axis=-1) > 0
    )
    assert (
        changed.any(axis=(1, 2)).all() and not changed.all()
    )  # the rendered robot covers part of each frame
    boxes = episode[contract.ROI_BOX_KEY]
    assert (boxes[:, 2] > boxes[:, 0]).all() and (boxes[:, 3] > boxes[:, 1]).all()
