"""Table I of Hamedani & Harati (2014) as seven configurations of the same machinery.

Every row labels the same frames with :func:`pcseg.pipeline.label_frame`, unsupervised
(``segments`` Gaussians from k-means, re-estimated each round, as in the paper), and only
the pairwise model, the number of pyramid levels and the inter-frame term change.

Modules in data-flow order: :mod:`~pcseg.evaluation.ablation.rows` (the seven rows and
their :class:`~pcseg.pipeline.LabelConfig`), :mod:`~pcseg.evaluation.ablation.data`
(synthetic sequences and the NYU labeled frames with ground truth),
:mod:`~pcseg.evaluation.ablation.run` (labeling and scoring every row, tuning the
smoothing scale) and :mod:`~pcseg.evaluation.ablation.outputs` (comparison with the
paper's ordering, markdown, CSV and chart). ``pcseg ablation`` runs it all.
:mod:`~pcseg.evaluation.ablation.quality` measures how clean the segments are (specks,
components, purity) and chose the default unary temperature on validation data.
"""

from pcseg.evaluation.ablation.data import (
    CLASS_NAMES,
    DATA_SETS,
    NYU_FRAMES,
    WALL_ID_BASE,
    AblationFrame,
    AblationSequence,
    nyu_sequences,
    shifted_frame,
    split_wall_truth,
    synth_sequences,
)
from pcseg.evaluation.ablation.outputs import (
    CSV_COLUMNS,
    ORDER_KEYS,
    SETTING_TITLES,
    TABLE_COLUMNS,
    markdown,
    ordering_agreement,
    paper_chain,
    write_outputs,
)
from pcseg.evaluation.ablation.quality import (
    QualityFrame,
    SegmentQuality,
    choose_temperature,
    leave_one_out,
    quality_table,
    segment_quality,
)
from pcseg.evaluation.ablation.rows import BASELINE, ROW_KEYS, ROWS, AblationRow, select_rows
from pcseg.evaluation.ablation.run import (
    SE_KEYS,
    AblationResult,
    paired_difference,
    run_ablation,
    run_row,
    sequence_se,
    tune_scales,
)

__all__ = [
    "BASELINE",
    "CLASS_NAMES",
    "CSV_COLUMNS",
    "DATA_SETS",
    "NYU_FRAMES",
    "ORDER_KEYS",
    "ROWS",
    "ROW_KEYS",
    "SETTING_TITLES",
    "SE_KEYS",
    "TABLE_COLUMNS",
    "WALL_ID_BASE",
    "AblationFrame",
    "AblationResult",
    "AblationRow",
    "AblationSequence",
    "QualityFrame",
    "SegmentQuality",
    "choose_temperature",
    "leave_one_out",
    "quality_table",
    "segment_quality",
    "markdown",
    "nyu_sequences",
    "ordering_agreement",
    "paired_difference",
    "paper_chain",
    "run_ablation",
    "run_row",
    "select_rows",
    "sequence_se",
    "shifted_frame",
    "split_wall_truth",
    "synth_sequences",
    "tune_scales",
    "write_outputs",
]
