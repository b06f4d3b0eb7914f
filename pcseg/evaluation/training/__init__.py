"""Supervised class models from labeled RGB-D frames, and the label kinds they use.

Modules in data-flow order: :mod:`~pcseg.evaluation.training.kinds` (label kinds: class
names by id, 0 = unlabeled), :mod:`~pcseg.evaluation.training.label_images` (reading and
checking label PNGs), :mod:`~pcseg.evaluation.training.label_maps` (class merges from
one kind to another), :mod:`~pcseg.evaluation.training.frames` (labeled frames from
folders and triples), :mod:`~pcseg.evaluation.training.fit` (per-class Gaussians over the
unaries' features, :func:`train`), :mod:`~pcseg.evaluation.training.forest_fit` (a
random forest over colour and gravity-aware geometry, :func:`train_forest`) and
:mod:`~pcseg.evaluation.training.model_file` (writing and reading the trained model files
that ``pcseg label --model`` reads).
"""

from pcseg.evaluation.training.fit import TrainingSummary, class_ids, lab_and_normals, train
from pcseg.evaluation.training.forest_fit import (
    DEFAULT_FEATURES,
    FOREST_KINDS,
    LAYOUT_FEATURES,
    forest_from_sklearn,
    frame_samples,
    train_forest,
)
from pcseg.evaluation.training.frames import (
    LabeledFrame,
    frame_folder_files,
    labeled_frames,
    load_labeled_frame,
)
from pcseg.evaluation.training.kinds import (
    LABEL_KINDS,
    NYU13_NAMES,
    NYU40_NAMES,
    STRUCTURE_NAMES,
    SYNTH_NAMES,
    UNLABELED,
    label_kind,
)
from pcseg.evaluation.training.label_images import check_label_ids, read_label_image
from pcseg.evaluation.training.label_maps import (
    BUILTIN_MAPS,
    LABEL_MAP_FORMAT,
    LABEL_MAP_VERSION,
    LabelMap,
    label_map_json,
    make_label_map,
    read_label_map,
)
from pcseg.evaluation.training.model_file import model_json, model_label_kind, save_trained_model

__all__ = [
    "BUILTIN_MAPS",
    "DEFAULT_FEATURES",
    "FOREST_KINDS",
    "LABEL_KINDS",
    "LABEL_MAP_FORMAT",
    "LABEL_MAP_VERSION",
    "LAYOUT_FEATURES",
    "NYU13_NAMES",
    "NYU40_NAMES",
    "STRUCTURE_NAMES",
    "SYNTH_NAMES",
    "UNLABELED",
    "LabelMap",
    "LabeledFrame",
    "TrainingSummary",
    "check_label_ids",
    "class_ids",
    "forest_from_sklearn",
    "frame_folder_files",
    "frame_samples",
    "lab_and_normals",
    "label_kind",
    "label_map_json",
    "labeled_frames",
    "load_labeled_frame",
    "make_label_map",
    "model_json",
    "model_label_kind",
    "read_label_image",
    "read_label_map",
    "save_trained_model",
    "train",
    "train_forest",
]
