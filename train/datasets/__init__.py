"""Stereo datasets in one sample format (see :mod:`train.datasets.sample`)."""

from train.datasets.base import StereoDataset, Transform
from train.datasets.builtin import BuiltinMotorcycle
from train.datasets.eth3d import ETH3D
from train.datasets.kitti import KITTI
from train.datasets.middlebury import MiddEval3, Middlebury2014
from train.datasets.mixture import Mixture
from train.datasets.ours import OurCorpus
from train.datasets.sample import collate, make_sample
from train.datasets.sceneflow import SceneFlow
from train.datasets.shards import ShardStream

#: ``format`` name (configs, ``--format``) -> loader class. ``builtin`` is the real pair
#: inside scikit-image and takes no folder.
LOADERS = {"ours": OurCorpus, "sceneflow": SceneFlow, "kitti": KITTI,
           "middlebury": MiddEval3, "eth3d": ETH3D, "builtin": BuiltinMotorcycle}
#: Streamed formats (``train.formats.STREAMED``) -> IterableDataset; training only.
STREAMS = {"shards": ShardStream}

__all__ = ["ETH3D", "KITTI", "LOADERS", "STREAMS", "BuiltinMotorcycle", "MiddEval3",
           "Middlebury2014", "Mixture", "OurCorpus", "SceneFlow", "ShardStream",
           "StereoDataset", "Transform", "collate", "make_sample"]
