"""Trained model files: the JSON model format of :mod:`pcseg.crf.models`, plus two entries.

``pcseg label --model`` reads them with :func:`pcseg.crf.models.load_model`, which ignores
the two additions: ``label_kind`` (the classes the ids refer to) and ``training`` (frames,
pixels per class, the feature settings; :class:`TrainingSummary`).
"""

from __future__ import annotations

import json
from os import PathLike
from pathlib import Path

from pcseg.atomic import write_text
from pcseg.crf import models
from pcseg.evaluation.training.fit import TrainingSummary
from pcseg.evaluation.training.kinds import LABEL_KINDS

__all__ = ["model_json", "model_label_kind", "save_trained_model"]


def model_json(model: models.ClassModel, kind: str,
               summary: TrainingSummary | None = None) -> dict:
    """Model file contents: ``model.to_json()`` plus ``label_kind`` and ``training``."""
    data = model.to_json()
    data["label_kind"] = kind
    if summary is not None:
        data["training"] = summary.to_dict()
    return data


def save_trained_model(path: str | PathLike, model: models.ClassModel, kind: str,
                       summary: TrainingSummary | None = None) -> None:
    """Write a trained model file atomically (read by :func:`pcseg.crf.models.load_model`)."""
    write_text(path, json.dumps(model_json(model, kind, summary), indent=1) + "\n")


def model_label_kind(path: str | PathLike) -> str | None:
    """The ``label_kind`` recorded in a model file, or None (files not made by training)."""
    try:
        kind = json.loads(Path(path).read_text()).get("label_kind")
    except (OSError, ValueError, AttributeError):
        return None
    return kind if kind in LABEL_KINDS else None
