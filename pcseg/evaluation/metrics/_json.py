"""Strict-JSON copies of metric results (``nan`` -> ``None``, ``inf`` -> ``"inf"``)."""

from __future__ import annotations

import math

import numpy as np

from pcseg.evaluation.metrics.confusion import SegmentMatching


def jsonable(x: object, include_overlap: bool = True) -> object:
    """Plain-Python, strictly JSON-valid copy: nan -> None, +-inf -> "inf"/"-inf"."""
    if isinstance(x, SegmentMatching):
        return x.to_dict(include_overlap=include_overlap)
    if hasattr(x, "to_dict"):
        return x.to_dict()
    if isinstance(x, tuple) and hasattr(x, "_asdict"):
        return {k: jsonable(v, include_overlap) for k, v in x._asdict().items()}
    if isinstance(x, dict):
        return {(int(k) if isinstance(k, (np.integer,)) else k): jsonable(v, include_overlap)
                for k, v in x.items()}
    if isinstance(x, np.ndarray):
        return jsonable(x.tolist(), include_overlap)
    if isinstance(x, (list, tuple)):
        return [jsonable(v, include_overlap) for v in x]
    if isinstance(x, (bool, np.bool_)):
        return bool(x)
    if isinstance(x, (int, np.integer)):
        return int(x)
    if isinstance(x, (float, np.floating)):
        x = float(x)
        if math.isnan(x):
            return None
        if math.isinf(x):
            return "inf" if x > 0 else "-inf"
        return x
    return x
