"""The whole ablation study of ``pcseg ablation``: data sets, settings, ``ablation.md``.

:func:`run_study` reads the data sets (:mod:`~pcseg.evaluation.ablation.data`), tunes the
smoothing scale per row on separate synthetic sequences when asked
(:func:`~pcseg.evaluation.ablation.run.tune_scales`), runs every row under each preset of
:class:`~pcseg.pipeline.LabelConfig` asked for (the paper's parameters and the new
defaults, by default) and with the tuned scales
(:func:`~pcseg.evaluation.ablation.run.run_ablation`)
and writes each data set's files (:func:`~pcseg.evaluation.ablation.outputs.write_outputs`)
and ``ablation.md`` with all of them under :data:`HEADER`.

:data:`DEFAULT_NYU` is where a checkout of the project keeps the NYU labeled frames:
``shared/data/nyuv2_labeled`` beside the checkout.
"""

from __future__ import annotations

import logging
import time
from collections.abc import Sequence
from os import PathLike
from pathlib import Path

from pcseg.atomic import write_text
from pcseg.errors import InputError, check_choice
from pcseg.evaluation.ablation.data import NYU_FRAMES, nyu_sequences, synth_sequences
from pcseg.evaluation.ablation.outputs import markdown, write_outputs
from pcseg.evaluation.ablation.rows import AblationRow
from pcseg.evaluation.ablation.run import run_ablation, tune_scales
from pcseg.pipeline import LabelConfig
from pcseg.pipeline.config import PRESETS

__all__ = ["DEFAULT_NYU", "DATA_CHOICES", "HEADER", "STUDY_PRESETS", "run_study"]

# The command's name: the log lines read as before the study left the command.
log = logging.getLogger("pcseg.ablation")

#: The NYU labeled frames beside a checkout (``pcseg/evaluation/ablation/`` -> checkout).
DEFAULT_NYU = Path(__file__).resolve().parents[3].parent / "shared" / "data" / "nyuv2_labeled"
#: The data sets a study runs on: one of them, or both.
DATA_CHOICES = ("nyu", "synth", "both")
#: The presets a study runs every row under, by default: the paper's and the new defaults.
STUDY_PRESETS = ("paper", "default")

#: The head of ``ablation.md`` (``str.format`` fields: segments, solver, rounds, width,
#: height, argv, minutes).
HEADER = """\
# Table I of Hamedani & Harati (2014), reproduced with pcseg

Seven configurations of the same labeling (`pcseg.pipeline.label_frame`, unsupervised,
{segments} segments, {solver}, {rounds} rounds, {width}x{height}), under the presets
{presets}; segments are matched to the
ground-truth classes by the Hungarian algorithm before scoring. H95 / Hmax: per-class 95th
percentile / maximum Hausdorff distance between the predicted and the ground-truth
boundary of each class, averaged over classes (a class never predicted counts as the image
diagonal, see "missed classes"); H95 all: the same between all predicted and all
ground-truth boundaries; lower is better. The paper's numbers are on NYU v1 (30 scenes,
its own re-labeling) in unstated units: compare orderings, not values.
Produced by `pcseg ablation {argv}` in {minutes:.1f} minutes.
"""


def run_study(out: str | PathLike, rows: Sequence[AblationRow], base: LabelConfig,
              size: tuple[int, int], *, data: str = "both",
              nyu_dir: str | PathLike = DEFAULT_NYU, sequences: int = 5, frames: int = 6,
              first_seed: int = 1, split_walls: bool = True,
              scales: Sequence[float] | None = (1, 4, 16, 64, 256), val_sequences: int = 3,
              val_frames: int = 4, val_seed: int = 101, argv: Sequence[str] = (),
              started: float | None = None,
              presets: Sequence[str] = STUDY_PRESETS) -> Path:
    """Run the ablation and write its outputs into ``out``.

    Everything is read and computed before anything is written: bad input (a missing
    NYU folder) fails before minutes of work, and ``out`` holds nothing then.

    Parameters
    ----------
    out : str or PathLike
        The output folder.
    rows : sequence of AblationRow
        The rows to run (:func:`~pcseg.evaluation.ablation.rows.select_rows`).
    base : LabelConfig
        What every row starts from (solver, segments, rounds); its preset fields are
        replaced by each of ``presets``.
    size : (int, int)
        Working (width, height); NYU frames are resized to it.
    data : {"nyu", "synth", "both"}
    nyu_dir : str or PathLike
        The ``nyuv2_labeled`` folder.
    sequences, frames : int
        Synthetic test sequences, and frames in each.
    first_seed : int
        Seed of the first synthetic test sequence.
    split_walls : bool
        Synthetic ground truth with one class per wall (else one wall class).
    scales : sequence of float or None
        Smoothing scales tried per row (beta, beta2, beta3 multiplied) on the validation
        sequences; None: only the paper's parameters.
    val_sequences, val_frames, val_seed : int
        The synthetic validation sequences of the scale choice (seeds apart from the test
        sequences').
    argv : sequence of str
        The command line, quoted in ``ablation.md``.
    started : float, optional
        :func:`time.perf_counter` when the run began (default: now), for the minutes in
        ``ablation.md``.
    presets : sequence of str
        Every row is run under each of these presets (:data:`pcseg.pipeline.config.PRESETS`),
        one setting each; the smoothing scales are tuned on the paper preset.

    Returns
    -------
    Path
        ``out/ablation.md``.

    Raises
    ------
    InputError
        For an unknown data set or preset, no preset, a missing NYU folder or validation
        seeds that overlap the test seeds.
    """
    t_start = time.perf_counter() if started is None else started
    check_choice("data set", data, DATA_CHOICES)
    presets = list(dict.fromkeys(presets))
    if not presets:
        raise InputError(f"no preset to run; expected some of {', '.join(PRESETS)}")
    for name in presets:
        check_choice("preset", name, PRESETS)
    datas = ["nyu", "synth"] if data == "both" else [data]
    # Read / render all data first: a bad --nyu-dir fails before minutes of work.
    sets = {}
    if "nyu" in datas:
        sets["nyu"] = nyu_sequences(nyu_dir, size)
    if "synth" in datas:
        sets["synth"] = synth_sequences(sequences, frames, size, first_seed,
                                        split_walls=split_walls)
    tuned, tuning = None, None
    if scales is not None:
        if val_seed < first_seed + sequences and val_seed + val_sequences > first_seed \
                and "synth" in datas:
            raise InputError(f"validation seeds {val_seed}.. overlap the test seeds "
                             f"{first_seed}..{first_seed + sequences - 1}")
        val = synth_sequences(val_sequences, val_frames, size, val_seed,
                              split_walls=split_walls)
        tuned, tuning = tune_scales(val, rows, base.with_preset("paper"), list(scales))
    results = {}
    for name in datas:
        results[name] = [run_ablation(sets[name], rows, base.with_preset(p), name, setting=p)
                         for p in presets]
        if tuned is not None:
            results[name].append(run_ablation(sets[name], rows, base.with_preset("paper"), name,
                                              tuned, setting="tuned"))
    # Everything is computed: only now does anything appear in out.
    out = Path(out)
    titles = {"nyu": f"NYU Depth v2 labeled frames ({', '.join(NYU_FRAMES)}; "
                     "structure classes floor / ceiling / wall / other)",
              "synth": f"Synthetic sequences ({sequences} x {frames} consecutive "
                       "frames, pcseg.synth; " + ("every wall its own class)" if split_walls
                                                   else "structure classes)")}
    sections = []
    for name in datas:
        paths = write_outputs(out, results[name], titles[name], tuning)
        sections.append(markdown(results[name], titles[name],
                                 tuning if name == datas[-1] else None)
                        + f"\n![{name}]({paths['png'].name})\n")
        log.info("wrote %s", ", ".join(str(p) for p in paths.values()))
    head = HEADER.format(segments=base.segments, solver=base.solver, rounds=base.rounds,
                         presets=", ".join(presets),
                         width=size[0], height=size[1], argv=" ".join(argv),
                         minutes=(time.perf_counter() - t_start) / 60)
    path = out / "ablation.md"
    write_text(path, head + "\n" + "\n".join(sections))
    log.info("ablation done in %.1f min", (time.perf_counter() - t_start) / 60)
    return path
