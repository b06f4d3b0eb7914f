"""Batch labeling: a manifest of frames and sequences, run as isolated, resumable items.

In data-flow order: :mod:`~pcseg.batch.manifest` reads and validates the manifest into
:class:`BatchItem` s (their options are the declared options of
:mod:`pcseg.pipeline.options`); :mod:`~pcseg.batch.inputs` lists every file an item reads
(:func:`list_inputs`, refusing system folders and special files);
:mod:`~pcseg.batch.hashing` hashes each item's options, output format and those files;
:mod:`~pcseg.batch.run` (:func:`run_batch`) decides what to run from the output folder
(:mod:`~pcseg.batch.folder`: its layout, lock and run token) and the results file
(:mod:`~pcseg.batch.results`) and runs the items on an engine
(:mod:`~pcseg.batch.engines`: a process pool or Ray), whose workers
(:mod:`~pcseg.batch.worker`) run each item's job in an item process
(:mod:`~pcseg.batch.item_process`, :func:`serve`); :mod:`~pcseg.batch.report` is what the
run did (:class:`BatchRun`, ``report.md``).
"""

from pcseg.batch.engines import ENGINES
from pcseg.batch.folder import (
                                FAILED,
                                ITEM_JSON,
                                ITEM_LOG,
                                ITEMS,
                                REPORT,
                                RESULTS,
                                STATE,
                                FolderLock,
)
from pcseg.batch.hashing import HASH_MODES, OUTPUT_FORMAT, HashingStopped, inputs_hash, item_hash
from pcseg.batch.inputs import MAX_ITEM_BYTES, MAX_ITEM_FILES, ItemInputs, list_inputs
from pcseg.batch.item_process import ITEM_COMMAND, serve
from pcseg.batch.manifest import (
                                ID_RE,
                                KIND_COMMANDS,
                                KINDS,
                                PATH_KEYS,
                                BatchItem,
                                manifest_options,
                                parse_defaults,
                                read_manifest,
)
from pcseg.batch.report import BatchRun, format_table, report_markdown
from pcseg.batch.results import ResultsLog, read_results
from pcseg.batch.run import ITEM_TIMEOUT_PER_FRAME_S, ITEM_TIMEOUT_S, item_timeout_s, run_batch
from pcseg.batch.worker import run_item

__all__ = [
    # manifest
    "BatchItem", "read_manifest", "parse_defaults", "manifest_options", "KINDS",
    "KIND_COMMANDS", "PATH_KEYS", "ID_RE",
    # inputs and hashing
    "ItemInputs", "list_inputs", "MAX_ITEM_FILES", "MAX_ITEM_BYTES",
    "HASH_MODES", "OUTPUT_FORMAT", "HashingStopped", "item_hash", "inputs_hash",
    # output folder, results file
    "RESULTS", "REPORT", "ITEMS", "FAILED", "STATE", "ITEM_JSON", "ITEM_LOG", "FolderLock",
    "ResultsLog", "read_results",
    # running
    "run_batch", "ENGINES", "run_item", "serve", "ITEM_COMMAND",
    "ITEM_TIMEOUT_S", "ITEM_TIMEOUT_PER_FRAME_S", "item_timeout_s",
    # what a run did
    "BatchRun", "format_table", "report_markdown",
]
