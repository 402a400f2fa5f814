"""HPP paired sequences (layout of :mod:`lerobot_lidea.convert.hpp_layout`) -> the stage-1 pair dataset.

One episode per sequence; each frame becomes ``observation.images.human`` +
``observation.images.pseudo_robot`` with its ``observation.roi_box`` (scaled with the images when resized).
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from lerobot_lidea.convert import hpp_layout
from lerobot_lidea.convert.config import ConvertConfig
from lerobot_lidea.convert.errors import BadInputError, Scope
from lerobot_lidea.convert.readers import load_json, load_npz, read_rgb
from lerobot_lidea.convert.record import PairRecord
from lerobot_lidea.convert.sources.base import EpisodeSpec, OpenEpisode, OutputKind, Source
from lerobot_lidea.convert.sources.common import require_key
from lerobot_lidea.dataset import contract


@ConvertConfig.register_subclass("hpp")
@dataclass
class HppConfig(ConvertConfig):
    image_height: int = 288
    image_width: int = 512

    def make_source(self) -> HppSource:
        return HppSource(self)


class HppSource(Source):
    output_kind = OutputKind.PAIRS_STAGE_1
    config: HppConfig

    @property
    def native_fps(self) -> float:
        """Rate of the sequences when sequence.json gives none."""
        return float(contract.DEFAULT_FPS)

    def list_episodes(self) -> list[EpisodeSpec]:
        root = Path(self.config.src)
        manifest_path = root / hpp_layout.MANIFEST_FILE
        manifest = load_json(manifest_path, "manifest")
        if manifest.get("format") != hpp_layout.HPP_FORMAT:
            raise BadInputError(manifest_path, "format", f"expected {hpp_layout.HPP_FORMAT!r}", Scope.EPISODE)
        sequences = require_key(manifest, "sequences", manifest_path)
        return [EpisodeSpec(str(s), str(root / hpp_layout.SEQUENCES_DIR / str(s))) for s in sequences]

    def open_episode(self, spec: EpisodeSpec) -> OpenEpisode:
        directory = Path(spec.path)
        meta_path = directory / hpp_layout.SEQUENCE_FILE
        meta = load_json(meta_path, "sequence")
        annotations_path = directory / hpp_layout.ANNOTATIONS_FILE
        annotations = load_npz(annotations_path, "annotations", Scope.EPISODE)
        num_frames = int(require_key(meta, "num_frames", meta_path))
        for key, shape in hpp_layout.ANNOTATION_SHAPES.items():
            value = require_key(annotations, key, annotations_path)
            if not hpp_layout.shape_matches(value.shape, (num_frames, *shape)):
                raise BadInputError(
                    annotations_path,
                    key,
                    f"expected shape {(num_frames, *shape)}, got {value.shape}",
                    Scope.EPISODE,
                )
        size = (int(require_key(meta, "height", meta_path)), int(require_key(meta, "width", meta_path)))
        stride = self.stride_for(float(meta.get("fps", self.native_fps)))
        frames = self._frames(directory, annotations, annotations_path, size, range(0, num_frames, stride))
        return OpenEpisode(str(meta.get("task", "")), frames)

    @staticmethod
    def _frames(
        directory: Path, annotations: dict, annotations_path: Path, size: tuple[int, int], indices: range
    ) -> Iterator[PairRecord | BadInputError]:
        for index in indices:
            frame_id = f"{index:06d}"
            human_path = directory / hpp_layout.HUMAN_DIR / hpp_layout.frame_name(index, ".jpg")
            pseudo_path = directory / hpp_layout.PSEUDO_ROBOT_DIR / hpp_layout.frame_name(index, ".png")
            try:
                for key in ("roi_box", "hand_keypoints_cam"):
                    if not np.isfinite(annotations[key][index]).all():
                        raise BadInputError(annotations_path, f"{key}[{index}]", "contains NaN or inf")
                images = {}
                for key, path in (
                    (contract.PAIR_HUMAN_KEY, human_path),
                    (contract.PAIR_PSEUDO_ROBOT_KEY, pseudo_path),
                ):
                    images[key] = read_rgb(path, key)
                    if images[key].shape[:2] != size:
                        raise BadInputError(
                            path, key, f"image size {images[key].shape[:2]} != sequence size {size}"
                        )
                yield PairRecord(
                    images=images,
                    roi_box=annotations["roi_box"][index].astype(np.float32),
                    frame_id=frame_id,
                    sources={
                        contract.PAIR_HUMAN_KEY: str(human_path),
                        contract.PAIR_PSEUDO_ROBOT_KEY: str(pseudo_path),
                        "roi_box": str(annotations_path),
                    },
                )
            except BadInputError as error:
                error.frame = frame_id
                yield error
