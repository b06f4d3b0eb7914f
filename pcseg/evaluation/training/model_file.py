"""Trained model files, of either kind, as ``pcseg train`` writes them.

- Gaussian class models: the JSON model format of :mod:`pcseg.crf.models`, plus two
  entries that :func:`pcseg.crf.models.load_model` ignores: ``label_kind`` (the classes the
  ids refer to) and ``training`` (frames, pixels per class, the feature settings;
  :class:`TrainingSummary`).
- Forests: the ``.npz`` archive of :mod:`pcseg.crf.forest`, whose ``meta`` JSON holds the
  same two entries.

``pcseg label --model`` reads both with :func:`pcseg.crf.forest.load_label_model`.
"""

from __future__ import annotations

import json
from os import PathLike
from pathlib import Path

from pcseg.atomic import write_text
from pcseg.crf import models
from pcseg.crf.forest import ForestModel, is_forest_file, load_forest, save_forest
from pcseg.errors import InputError
from pcseg.evaluation.training.fit import TrainingSummary
from pcseg.evaluation.training.kinds import LABEL_KINDS

__all__ = ["model_json", "model_label_kind", "save_trained_model"]


def model_json(model: models.ClassModel, kind: str,
               summary: TrainingSummary | None = None) -> dict:
    """Gaussian model file contents: ``model.to_json()`` plus ``label_kind`` and ``training``."""
    data = model.to_json()
    data["label_kind"] = kind
    if summary is not None:
        data["training"] = summary.to_dict()
    return data


def save_trained_model(path: str | PathLike, model: models.ClassModel | ForestModel, kind: str,
                       summary: TrainingSummary | None = None) -> None:
    """Write a trained model file atomically (read by :func:`pcseg.crf.forest.load_label_model`).

    Parameters
    ----------
    path : str or Path
    model : pcseg.crf.models.ClassModel or pcseg.crf.forest.ForestModel
        Gaussians are written as JSON, a forest as ``.npz``, whatever the file's suffix.
    kind : str
        Label kind of the model's class ids.
    summary : TrainingSummary, optional
    """
    if isinstance(model, ForestModel):
        extra = {**model.extra, "label_kind": kind}
        if summary is not None:
            extra["training"] = summary.to_dict()
        model.extra = extra
        save_forest(path, model)
        return
    write_text(path, json.dumps(model_json(model, kind, summary), indent=1) + "\n")


def model_label_kind(path: str | PathLike) -> str | None:
    """The ``label_kind`` recorded in a model file, or None (files not made by training)."""
    try:
        if is_forest_file(path):
            kind = load_forest(path).extra.get("label_kind")
        else:
            kind = json.loads(Path(path).read_text()).get("label_kind")
    except (OSError, ValueError, AttributeError, InputError):
        return None
    return kind if kind in LABEL_KINDS else None
