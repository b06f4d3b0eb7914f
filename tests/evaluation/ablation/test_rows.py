"""The seven configurations of Table I (pcseg.evaluation.ablation.rows)."""


import pytest

from pcseg.errors import InputError
from pcseg.evaluation import ablation
from pcseg.pipeline import LabelConfig
from pcseg.pipeline.config import DEFAULT_TEMPERATURE


def test_the_seven_rows_of_table_one():
    rows = ablation.ROWS
    assert [r.name for r in rows] == ["CRF", "Multi-scale CRF [3]", "Lai [27]", "Guan [28]",
                                      "Only frame cliques", "Only region potential",
                                      "Proposed (full)"]
    assert [r.paper_hausdorff for r in rows] == [5.31, 4.12, 3.74, 5.12, 2.40, 2.55, 2.35]
    cfg = {r.key: r.config() for r in rows}
    assert (cfg["crf"].pairwise, cfg["crf"].levels, cfg["crf"].beta3) == ("potts", 1, 0.0)
    assert (cfg["multiscale"].pairwise, cfg["multiscale"].levels) == ("potts", 3)
    assert cfg["lai"].pairwise == "convexity" and cfg["guan"].pairwise == "plane"
    assert (cfg["frame_only"].pairwise, cfg["frame_only"].beta3) == ("potts", 3.0)
    assert (cfg["region_only"].pairwise, cfg["region_only"].beta3) == ("region", 0.0)
    full = cfg["full"]
    assert (full.pairwise, full.levels, full.beta, full.beta2, full.beta3) == \
        ("region", 3, 0.5, 1.0, 3.0)
    assert full.unary_temperature == 1.0          # the paper preset unless told
    assert ablation.ROWS[-1].config(LabelConfig()).unary_temperature == DEFAULT_TEMPERATURE
    scaled = ablation.ROWS[-1].config(scale=4)
    assert (scaled.beta, scaled.beta2, scaled.beta3) == (2.0, 4.0, 12.0)
    with pytest.raises(InputError, match="valid choices: crf, multiscale"):
        ablation.select_rows(["crf", "grabcut"])
