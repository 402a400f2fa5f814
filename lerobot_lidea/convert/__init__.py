"""Dataset converters into LIDEA LeRobotDatasets (``lidea-convert``) and pseudo-robot pair synthesis
(``lidea-synthesize-pseudo``); see docs/converters.md.

Readers (``sources/``) turn each dataset's files into :class:`record.FrameRecord` and
:class:`record.PairRecord`; :mod:`contract_frames` maps them onto the data contract (the frames are built by
:mod:`lerobot_lidea.dataset.frames`); :mod:`pipeline` runs the conversion jobs on the package's resumable,
sharded, parallel writer (:mod:`lerobot_lidea.dataset.sharded_writer`).
"""
