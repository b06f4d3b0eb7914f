"""The seven rows of Table I of Hamedani & Harati (2014) as label configurations.

Every row is the same unsupervised labeling with only the pairwise model, the number of
pyramid levels and the inter-frame term changed (:data:`ROWS`):

=========================  =====================  ======  ===========  =================
row                        pairwise               levels  frame term   paper Hausdorff
=========================  =====================  ======  ===========  =================
CRF                        potts (eq. 5)          1       no           5.31
Multi-scale CRF [3]        potts                  3       no           4.12
Lai [27]                   convexity              1       no           3.74
Guan [28]                  plane                  1       no           5.12
Only frame cliques         potts                  3       yes          2.40
Only region potential      region (eq. 8)         3       no           2.55
Proposed (full)            region                 3       yes          2.35
=========================  =====================  ======  ===========  =================

The "only ..." rows are the proposed method without one of its two new cliques, so they
keep its pyramid; the three rows of other authors' pairwise models run single-scale, as
those methods do.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, replace

import numpy as np

from pcseg.errors import InputError, check_choice
from pcseg.pipeline import LabelConfig

__all__ = ["BASELINE", "ROWS", "ROW_KEYS", "AblationRow", "select_rows"]


@dataclass(frozen=True)
class AblationRow:
    """One row of Table I.

    Attributes
    ----------
    key : str
        Short name (``"crf"``).
    name : str
        As in the paper's table.
    paper_hausdorff : float
        The paper's value (NYU v1, 30 scenes; units not stated).
    pairwise : str
        Key of :data:`pcseg.crf.pairwise.PAIRWISE`.
    levels : int
        Pyramid levels (1 = single scale).
    frame_term : bool
        Whether the inter-frame clique (beta3) is on.
    description : str
        What the row stands for, one line.
    """

    key: str
    name: str
    paper_hausdorff: float
    pairwise: str
    levels: int
    frame_term: bool
    description: str

    def config(self, base: LabelConfig | None = None, scale: float = 1.0) -> LabelConfig:
        """The :class:`LabelConfig` of this row.

        Parameters
        ----------
        base : LabelConfig, optional
            Everything but the pairwise model, levels and the frame term (default: the
            paper's parameters, ``LabelConfig.paper()``).
        scale : float
            Smoothing scale: beta, beta2 and beta3 of ``base`` are multiplied by it.

        Returns
        -------
        LabelConfig
        """
        base = base or LabelConfig.paper()
        if not (np.isfinite(scale) and scale > 0):
            raise InputError(f"smoothing scale is {scale}; expected a positive number")
        return replace(base, pairwise=self.pairwise, levels=self.levels,
                       beta=base.beta * scale, beta2=base.beta2 * scale,
                       beta3=base.beta3 * scale if self.frame_term else 0.0)


#: The seven rows, in the order of the paper's Table I.
ROWS = (
    AblationRow("crf", "CRF", 5.31, "potts", 1, False,
                "plain Potts CRF (eq. 5), single scale"),
    AblationRow("multiscale", "Multi-scale CRF [3]", 4.12, "potts", 3, False,
                "Potts on the Haar pyramid, inter-scale cliques (Kato et al.)"),
    AblationRow("lai", "Lai [27]", 3.74, "convexity", 1, False,
                "normal-angle pairwise, strong across convex, weak across concave creases"),
    AblationRow("guan", "Guan [28]", 5.12, "plane", 1, False,
                "pairwise from normal difference and intensity gradient"),
    AblationRow("frame_only", "Only frame cliques", 2.40, "potts", 3, True,
                "multi-scale Potts + inter-frame cliques (same pixel)"),
    AblationRow("region_only", "Only region potential", 2.55, "region", 3, False,
                "multi-scale + region/LBP pairwise (eq. 8)"),
    AblationRow("full", "Proposed (full)", 2.35, "region", 3, True,
                "multi-scale + region pairwise + inter-frame cliques"),
)
ROW_KEYS = tuple(r.key for r in ROWS)

#: Row every other row is compared with, frame by frame
#: (:func:`pcseg.evaluation.ablation.run.paired_difference`).
BASELINE = "crf"


def select_rows(keys: Sequence[str] | None = None) -> list[AblationRow]:
    """Rows by key (default all seven), in :data:`ROWS` order.

    Parameters
    ----------
    keys : sequence of str, optional
        Keys of :data:`ROW_KEYS`; an unknown key raises :class:`InputError`.

    Returns
    -------
    list of AblationRow
    """
    if keys is None:
        return list(ROWS)
    for k in keys:
        check_choice("ablation row", k, ROW_KEYS)
    return [r for r in ROWS if r.key in set(keys)]
