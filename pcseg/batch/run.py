"""Batch labeling: a manifest of frames and sequences, run as isolated, resumable items.

A batch is a manifest (CSV or JSON lines) of *items*; each item is one ``pcseg label`` frame
or one ``pcseg sequence`` folder, with its own options. :func:`read_manifest` validates the
whole manifest before anything runs; :func:`run_batch` runs the items that need running on
an engine and records each outcome in an append-only results file.

Manifest
--------
CSV with a header row, or JSON lines (one object per line; a ``.json`` file may also hold
one array of objects). Blank lines and lines starting with ``#`` are ignored. Keys:

``id``        optional; ``[A-Za-z0-9][A-Za-z0-9._-]*``, at most 128 characters, unique. The
              default is the input's name and a hash of its path (``rgb-3f2a9c1e``).
``kind``      ``frame`` or ``sequence``; inferred from ``input`` (sequence) or
              ``color``/``depth`` (frame) when left out.
``input``     sequence folder (kind sequence).
``color``, ``depth``
              colour and depth files (kind frame); a frame also needs ``depth_scale`` and
              either ``intrinsics`` (Open3D JSON) or all of ``fx fy cx cy``.
any option    of ``pcseg label`` (frames) or ``pcseg sequence`` (sequences), named like the
              long option without the dashes, ``-`` or ``_`` alike: ``solver``, ``segments``,
              ``levels``, ``labels``, ``clique``, ``max_frames``, ``no_render`` (true/false),
              ... The list is read from the two commands' parsers, so new options of those
              commands are accepted as they appear.

Empty cells (CSV) and ``null`` (JSON) leave an option at the command's default. Relative
paths are relative to the manifest's folder. A manifest that does not parse, an unknown
key (the message lists the valid ones), a value of the wrong type, an unknown choice
(solver, clique, format, edges, labels), a missing required key or a repeated id raises
:class:`pcseg.errors.InputError` naming the line, before anything is written. Problems
with the input files themselves (missing, corrupt, bad intrinsics) are not manifest errors:
the item fails with the command's message and the batch goes on.

Output folder
-------------
``results.jsonl``  one JSON object per finished item attempt, appended and fsync'd line by
                   line; the last record of an id is its state. A partial last line (a run
                   killed while writing) is ignored on reading and cut off before appending.
``items/<id>/``    the command's outputs of a done item, plus ``item.json`` (its record) and
                   ``log.txt``. An item is written under ``items/.tmp-<id>-<attempt>/`` and
                   renamed to ``items/<id>/`` only when complete.
``failed/<id>/``   ``log.txt`` of the last failed attempt (no outputs).
``report.md``      the report of the last run.
``.batch/``        the lock held while a run uses the folder, and the run token.

Resuming
--------
An item's hash covers its kind, its options and its input files: with ``hash="content"``
(the default) the SHA-256 of the bytes of every input file (for a sequence, every regular
file under the folder, by path relative to the folder; symbolic links followed), so a run
is skipped exactly when nothing it reads has changed, wherever the data has been moved; with
``hash="stat"`` each file's name, size and modification time (fast on large data, but a
copy or ``touch`` counts as a change; switching between the two reruns every item). The
pcseg version is not part of the hash. A rerun
runs the items that are new, whose hash changed, or whose output folder is missing; items
done with the same hash are kept, and so are items that failed with the same hash (they
would fail again) unless ``retry_failed``, which reruns the failed items and only those. An
item folder that a killed run renamed into place but did not record is adopted from its
``item.json`` instead of being run again.

Fault isolation
---------------
Every item runs in an *item process* (``python -c "from pcseg.batch import serve; serve()"``)
supervised by an engine worker; the item process stays up for the next items (so that
imports and compiled kernels are paid once per worker) and is replaced after a crash. A
failing item (the command's exit status 2 for bad input, an exception, an exit or a signal
such as a segfault, a kill by the kernel's out-of-memory killer, ``memory_limit_mb``
exceeded, ``timeout_s`` exceeded) gets a ``failed`` record with the error and the batch goes
on. Item processes and pool workers die with their parent (Linux ``PR_SET_PDEATHSIG``), so
a killed batch leaves nothing running, and a worker left over from a killed run never
renames an item into place (it checks the run token first).

Engines
-------
``local``  a ``concurrent.futures.ProcessPoolExecutor`` of ``workers`` processes.
``ray``    one Ray task per item (``pip install pcseg[ray]``) on a local cluster started for
           the run (``ray.init(num_cpus=workers)``) or an existing one (``address``). The
           output folder and the inputs must be on a file system the workers share.
"""

from __future__ import annotations

import argparse
import concurrent.futures as cf
import csv
import functools
import hashlib
import io
import json
import logging
import math
import os
import re
import select
import shutil
import signal
import socket
import stat
import subprocess
import sys
import time
import uuid
from dataclasses import dataclass, field
from datetime import datetime, timezone
from pathlib import Path

from pcseg.output.atomic import write_text
from pcseg.errors import InputError, check_choice

log = logging.getLogger(__name__)

__all__ = ["Item", "read_manifest", "parse_defaults", "item_hash", "read_results",
           "run_batch", "BatchRun", "run_item", "serve", "KINDS", "ENGINES", "HASH_MODES",
           "format_table", "report_markdown"]

KINDS = ("frame", "sequence")
ENGINES = ("local", "ray")
HASH_MODES = ("content", "stat")

RESULTS = "results.jsonl"
REPORT = "report.md"
ITEMS = "items"
FAILED = "failed"
STATE = ".batch"
ITEM_JSON = "item.json"
ITEM_LOG = "log.txt"

ID_RE = re.compile(r"[A-Za-z0-9][A-Za-z0-9._-]{0,127}")
MANIFEST_MAX_BYTES = 64 * 2 ** 20
VALUE_MAX_CHARS = 4096
INT_MAX = 2 ** 63

#: Manifest keys holding paths: resolved against the manifest folder and hashed by content.
PATH_KEYS = ("input", "color", "depth", "intrinsics", "model", "prev_labels")
#: Options of the commands that the batch sets itself.
RESERVED = ("help", "out", "verbose", "quiet", "no_progress")
#: Item processes are replaced after this many items (bounds any slow memory growth).
ITEMS_PER_PROCESS = 25
POLL_S = 0.2
#: Test hook: ``id=mode[,id=mode]`` makes those items fail on purpose in the item process
#: (mode exit, segv, oom, hang or raise); used by the fault-isolation tests.
FAULT_ENV = "PCSEG_BATCH_FAULT"
THREAD_ENV = ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "NUMBA_NUM_THREADS")


def _now():
    return datetime.now(timezone.utc).isoformat(timespec="milliseconds")


# --------------------------------------------------------------------------- options

@dataclass(frozen=True)
class OptionSpec:
    """One option of ``pcseg label`` / ``pcseg sequence`` as a manifest key.

    Attributes
    ----------
    key : str
        Manifest key (the long option without dashes, ``_`` for ``-``).
    flag : str or None
        The command-line option (``--depth-scale``); None for the positional ``input``.
    type : type
        ``bool`` (a flag), ``int``, ``float`` or ``str``.
    """

    key: str
    flag: str | None
    type: type


@functools.lru_cache(maxsize=None)
def option_specs():
    """Manifest keys per kind, read from the parsers of the two commands.

    Returns
    -------
    specs : dict of str -> dict of str -> OptionSpec
        ``"frame"`` (``pcseg label``) and ``"sequence"`` (``pcseg sequence``).
    """
    from pcseg.apps import label, sequence
    out = {}
    for kind, module in (("frame", label), ("sequence", sequence)):
        specs = {}
        for action in module.build_parser()._actions:
            longs = [s for s in action.option_strings if s.startswith("--")]
            if not action.option_strings:
                key, flag = action.dest, None
            elif longs:
                key, flag = longs[0][2:].replace("-", "_"), longs[0]
            else:
                continue
            if key in RESERVED:
                continue
            if isinstance(action, argparse._StoreTrueAction):
                typ = bool
            elif type(action) is argparse._StoreAction and action.nargs is None:
                typ = action.type if action.type in (int, float) else str
            else:
                continue
            specs[key] = OptionSpec(key, flag, typ)
        out[kind] = specs
    return out


@functools.lru_cache(maxsize=None)
def _choices():
    """Manifest keys with a closed set of values -> the valid values."""
    from pcseg.io import FORMATS
    from pcseg.crf.features import EDGE_MODES
    from pcseg.crf.solvers import SOLVERS
    from pcseg.temporal import CLIQUE_MODES
    choices = {"solver": tuple(SOLVERS), "edges": tuple(EDGE_MODES),
               "clique": tuple(CLIQUE_MODES), "format": ("auto", *FORMATS)}
    try:
        from pcseg.apps.label import LABEL_MODES
        choices["labels"] = tuple(LABEL_MODES)
    except ImportError:
        pass
    return choices


_TRUE = {"1", "true", "yes", "y", "on"}
_FALSE = {"0", "false", "no", "n", "off"}


def _convert(value, spec, where):
    """A manifest value as the option's type; InputError naming ``where`` otherwise."""
    what = f"{where}: {spec.key} is {value!r}"
    if isinstance(value, (list, dict)):
        raise InputError(f"{what}; expected a single value, not a {type(value).__name__}")
    if spec.type is bool:
        if isinstance(value, bool):
            return value
        if isinstance(value, int) and value in (0, 1):
            return bool(value)
        if isinstance(value, str) and value.strip().lower() in _TRUE | _FALSE:
            return value.strip().lower() in _TRUE
        raise InputError(f"{what}; expected true or false")
    if spec.type is int:
        v = value
        if isinstance(v, str):
            try:
                v = int(v.strip())
            except ValueError:
                v = None
        elif isinstance(v, float) and math.isfinite(v) and v.is_integer():
            v = int(v)
        if isinstance(v, bool) or not isinstance(v, int) or abs(v) >= INT_MAX:
            raise InputError(f"{what}; expected an integer")
        return v
    if spec.type is float:
        v = value
        if isinstance(v, str):
            try:
                v = float(v.strip())
            except ValueError:
                v = None
        if isinstance(v, bool) or not isinstance(v, (int, float)):
            raise InputError(f"{what}; expected a number")
        try:
            v = float(v)
        except OverflowError:
            v = math.inf
        if not math.isfinite(v):
            raise InputError(f"{what}; expected a finite number")
        return v
    if not isinstance(value, str):
        raise InputError(f"{what}; expected text")
    return value


def _check_text(value, where, key):
    if len(value) > VALUE_MAX_CHARS:
        raise InputError(f"{where}: {key} is {len(value)} characters long; expected at most "
                         f"{VALUE_MAX_CHARS}")
    bad = next((c for c in value if c in "\x00\r\n"), None)
    if bad is not None:
        raise InputError(f"{where}: {key} {value[:60]!r} contains the control character "
                         f"{bad!r}; expected a single line of text")


def _norm_key(key):
    return str(key).strip().lower().replace("-", "_")


def parse_defaults(pairs):
    """``KEY=VALUE`` strings (``pcseg batch --set``) as a dict of option defaults.

    Parameters
    ----------
    pairs : list of str

    Returns
    -------
    defaults : dict of str -> str
        Validated against each item's kind by :func:`read_manifest`.
    """
    valid = sorted(set(option_specs()["frame"]) | set(option_specs()["sequence"]))
    valid = [k for k in valid if k not in ("input", "color", "depth")]
    out = {}
    for pair in pairs or ():
        key, sep, value = str(pair).partition("=")
        key = _norm_key(key)
        if not sep or not key:
            raise InputError(f"--set {pair!r} is not KEY=VALUE (e.g. --set segments=3)")
        check_choice("--set option", key, valid)
        _check_text(value, f"--set {key}", key)
        if key in PATH_KEYS and value.strip():
            value = os.path.abspath(os.path.expanduser(value.strip()))  # relative to the cwd
        out[key] = value
    return out


# --------------------------------------------------------------------------- manifest

@dataclass
class Item:
    """One manifest entry: a frame for ``pcseg label`` or a folder for ``pcseg sequence``.

    Attributes
    ----------
    id : str
        Unique name; the item's folder is ``items/<id>``.
    kind : str
        ``"frame"`` or ``"sequence"``.
    options : dict of str -> bool, int, float or str
        Manifest keys (including the inputs) with typed values; paths absolute.
    where : str
        The manifest line, for messages.
    """

    id: str
    kind: str
    options: dict
    where: str = ""

    @property
    def app(self):
        """The command that labels this item: ``"label"`` or ``"sequence"``."""
        return "label" if self.kind == "frame" else "sequence"

    @property
    def inputs(self):
        """dict of str -> str: the path-valued keys of the item."""
        return {k: self.options[k] for k in PATH_KEYS if k in self.options}

    def argv(self, out=None):
        """The command's arguments for this item.

        Parameters
        ----------
        out : str or Path, optional
            Output folder; ``--out`` is appended when given.

        Returns
        -------
        argv : list of str
            For ``apps.label.main`` / ``apps.sequence.main``.
        """
        specs = option_specs()[self.kind]
        argv = []
        for key, spec in specs.items():
            if key in self.options and spec.flag is None:
                argv.append(str(self.options[key]))
        for key in sorted(self.options):
            spec = specs[key]
            value = self.options[key]
            if spec.flag is None:
                continue
            if spec.type is bool:
                if value:
                    argv.append(spec.flag)
            else:
                argv.append(f"{spec.flag}={value!r}" if spec.type is float
                            else f"{spec.flag}={value}")
        if self.kind == "sequence":
            argv.append("--no-progress")
        if out is not None:
            argv += ["--out", str(out)]
        return argv


def _read_text(path):
    path = Path(path)
    try:
        st = os.stat(path)
    except (OSError, ValueError):
        raise InputError(f"manifest {str(path)!r} does not exist") from None
    if not stat.S_ISREG(st.st_mode):
        raise InputError(f"manifest {str(path)!r} is not a regular file")
    if st.st_size > MANIFEST_MAX_BYTES:
        raise InputError(f"manifest {str(path)!r} is {st.st_size} bytes; expected at most "
                         f"{MANIFEST_MAX_BYTES} (split the batch)")
    try:
        data = path.read_bytes()
        text = data.decode("utf-8-sig")
    except OSError as exc:
        raise InputError(f"manifest {str(path)!r} could not be read ({exc})") from None
    except UnicodeDecodeError as exc:
        raise InputError(f"manifest {str(path)!r} is not UTF-8 text (byte {exc.start}); "
                         "expected CSV or JSON lines") from None
    if "\x00" in text:
        raise InputError(f"manifest {str(path)!r} holds NUL bytes; expected CSV or JSON lines text")
    return text


def _manifest_format(path, text):
    suffix = Path(path).suffix.lower()
    if suffix == ".csv":
        return "csv"
    if suffix in (".jsonl", ".ndjson", ".json"):
        return "json"
    first = next((ln.strip() for ln in text.splitlines()
                  if ln.strip() and not ln.strip().startswith("#")), "")
    return "json" if first[:1] in ("{", "[") else "csv"


def _json_rows(name, text):
    stripped = text.strip()
    if stripped.startswith("["):
        try:
            entries = json.loads(stripped)
        except (ValueError, RecursionError) as exc:
            raise InputError(f"manifest {name!r} is not a JSON array of objects ({exc})") from None
        if not isinstance(entries, list):
            raise InputError(f"manifest {name!r} is not a JSON array of objects")
        rows = [(f"manifest {name!r} entry {k + 1}", e) for k, e in enumerate(entries)]
    else:
        rows = []
        for no, line in enumerate(text.split("\n"), 1):
            line = line.strip()
            if not line or line.startswith("#"):
                continue
            where = f"manifest {name!r} line {no}"
            try:
                rows.append((where, json.loads(line)))
            except (ValueError, RecursionError) as exc:
                raise InputError(f"{where} is not a JSON object ({exc}); expected one object "
                                 "per line") from None
    for where, row in rows:
        if not isinstance(row, dict):
            raise InputError(f"{where} is a JSON {type(row).__name__}; expected an object "
                             "such as {\"input\": \"seq/\", \"segments\": 3}")
    return rows


def _csv_rows(name, text):
    rows, header = [], None
    reader = csv.reader(io.StringIO(text, newline=""), strict=True)
    try:
        for cells in reader:
            where = f"manifest {name!r} line {reader.line_num}"
            if not any(c.strip() for c in cells) or cells[0].strip().startswith("#"):
                continue
            if header is None:
                header = [_norm_key(c) for c in cells]
                if "" in header:
                    raise InputError(f"{where}: the header has an empty column name "
                                     f"({cells}); expected names such as id,input,segments")
                dup = sorted({h for h in header if header.count(h) > 1})
                if dup:
                    raise InputError(f"{where}: the header repeats column {dup[0]!r}")
                continue
            if len(cells) > len(header):
                raise InputError(f"{where} has {len(cells)} cells but the header has "
                                 f"{len(header)} columns")
            rows.append((where, {h: c for h, c in zip(header, cells)}))
    except csv.Error as exc:
        raise InputError(f"manifest {name!r} line {reader.line_num} is not valid CSV ({exc})") \
            from None
    if header is None:
        raise InputError(f"manifest {name!r} has no header row; expected CSV with a header "
                         "(e.g. id,input,segments) or JSON lines")
    return rows


def _default_id(kind, options):
    main = options["input"] if kind == "sequence" else options["color"]
    stem = Path(main).name if kind == "sequence" else Path(main).stem
    stem = re.sub(r"[^A-Za-z0-9._-]", "_", stem).lstrip("._-")[:60] or "item"
    digest = hashlib.sha1("\0".join([kind, *(options[k] for k in ("input", "color", "depth")
                                            if k in options)]).encode()).hexdigest()[:8]
    return f"{stem}-{digest}"


def _make_item(where, row, base, defaults):
    specs = option_specs()
    row = dict(row)
    normed = {}
    for key, value in row.items():
        k = _norm_key(key)
        if k in normed:
            raise InputError(f"{where}: key {key!r} is given twice")
        normed[k] = value
    row = {k: v for k, v in normed.items()
           if v is not None and not (isinstance(v, str) and not v.strip())}
    for k, v in row.items():
        if isinstance(v, str):
            _check_text(v, where, k)
    item_id = row.pop("id", None)
    kind = row.pop("kind", None)
    if kind is None:
        if "input" in row and not ({"color", "depth"} & set(row)):
            kind = "sequence"
        elif "input" not in row and ({"color", "depth"} & set(row)):
            kind = "frame"
        else:
            raise InputError(f"{where}: cannot tell the item's kind; give kind (frame or "
                             "sequence), or input (a sequence folder), or color and depth "
                             "(a frame)")
    if not isinstance(kind, str):
        raise InputError(f"{where}: kind is {kind!r}; expected frame or sequence")
    try:
        kind = check_choice("kind", kind.strip().lower(), KINDS)
    except InputError as exc:
        raise InputError(f"{where}: {exc}") from None
    valid = specs[kind]
    unknown = sorted(set(row) - set(valid))
    if unknown:
        other = "sequence" if kind == "frame" else "frame"
        hint = f" (an option of {other} items)" if unknown[0] in specs[other] else ""
        raise InputError(f"{where}: unknown key {unknown[0]!r} for a {kind} item{hint}; valid "
                         f"keys: {', '.join(['id', 'kind', *valid])}")
    for key, value in (defaults or {}).items():
        if key in valid and key not in row:
            row[key] = value
    opts = {key: _convert(value, valid[key], where) for key, value in row.items()}
    for key in [k for k in opts if valid[k].type is bool and not opts[k]]:
        del opts[key]  # false flags are the commands' defaults
    choices = _choices()
    for key, value in opts.items():
        if key in choices:
            try:
                check_choice(key, value, choices[key])
            except InputError as exc:
                raise InputError(f"{where}: {exc}") from None
    if kind == "sequence":
        if "input" not in opts:
            raise InputError(f"{where}: a sequence item needs input (the sequence folder)")
    else:
        missing = [k for k in ("color", "depth", "depth_scale") if k not in opts]
        if missing:
            raise InputError(f"{where}: a frame item needs color, depth and depth_scale "
                             f"(stored depth units per metre); missing: {', '.join(missing)}")
        pinhole = [k for k in ("fx", "fy", "cx", "cy") if k in opts]
        if "intrinsics" in opts and pinhole:
            raise InputError(f"{where}: give either intrinsics or fx/fy/cx/cy, not both")
        if "intrinsics" not in opts and len(pinhole) != 4:
            raise InputError(f"{where}: a frame item needs intrinsics (Open3D JSON) or all of "
                             f"fx fy cx cy (given: {', '.join(pinhole) or 'none'})")
    for key in PATH_KEYS:
        if key in opts:
            p = Path(os.path.expanduser(opts[key]))
            opts[key] = os.path.abspath(p if p.is_absolute() else Path(base) / p)
    if item_id is None:
        item_id = _default_id(kind, opts)
    elif isinstance(item_id, int) and not isinstance(item_id, bool):
        item_id = str(item_id)
    if not isinstance(item_id, str) or not ID_RE.fullmatch(item_id.strip()):
        raise InputError(f"{where}: id {item_id!r} is not a valid item id; expected 1-128 "
                         "letters, digits, '.', '_' or '-', starting with a letter or digit")
    return Item(item_id.strip(), kind, opts, where)


def read_manifest(path, defaults=None):
    """Read and validate a batch manifest.

    Parameters
    ----------
    path : str or Path
        CSV (``.csv``) or JSON lines (``.jsonl``, ``.ndjson``, ``.json``; other suffixes
        are sniffed); see the module documentation for the keys.
    defaults : dict of str -> str, optional
        Option values for the items that do not set them (``--set``), applied to the kinds
        that have the option.

    Returns
    -------
    items : list of Item
        In manifest order.

    Raises
    ------
    InputError
        Naming the line and what was expected, for any problem in the manifest.
    """
    text = _read_text(path)
    name = str(path)
    base = Path(path).resolve().parent
    fmt = _manifest_format(path, text)
    rows = _json_rows(name, text) if fmt == "json" else _csv_rows(name, text)
    items = [_make_item(where, row, base, defaults) for where, row in rows]
    if not items:
        raise InputError(f"manifest {name!r} lists no items")
    seen = {}
    for item in items:
        if item.id in seen:
            raise InputError(f"{item.where}: id {item.id!r} is also used at {seen[item.id]}; "
                             "expected unique ids (give an explicit id to items with the same "
                             "inputs)")
        seen[item.id] = item.where
    return items


# --------------------------------------------------------------------------- hashing

def _file_digest(path, mode):
    """Digest text of one file: its content's SHA-256 or its name, size and mtime."""
    try:
        st = os.stat(path)
    except (OSError, ValueError) as exc:
        return f"missing:{type(exc).__name__}"
    if not stat.S_ISREG(st.st_mode):
        return "not-a-regular-file"
    if mode == "stat":
        return f"{Path(path).name}:{st.st_size}:{st.st_mtime_ns}"
    h = hashlib.sha256()
    try:
        with open(path, "rb") as fh:
            for chunk in iter(functools.partial(fh.read, 2 ** 20), b""):
                h.update(chunk)
    except OSError as exc:
        return f"unreadable:{type(exc).__name__}"
    return h.hexdigest()


def _walk_files(root):
    """Regular files under ``root`` (relative path, absolute path), sorted; links followed."""
    out, seen = [], set()

    def visit(folder, rel):
        try:
            st = os.stat(folder)
            if (st.st_dev, st.st_ino) in seen:
                return
            seen.add((st.st_dev, st.st_ino))
            entries = sorted(os.scandir(folder), key=lambda e: e.name)
        except OSError:
            return
        for entry in entries:
            try:
                is_dir = entry.is_dir()
            except OSError:
                continue
            sub = f"{rel}/{entry.name}" if rel else entry.name
            if is_dir:
                visit(entry.path, sub)
            else:
                out.append((sub, entry.path))

    visit(root, "")
    return out


def item_hash(item, mode="content"):
    """Hash of an item's kind, options and input files.

    Parameters
    ----------
    item : Item
    mode : str
        ``"content"``: SHA-256 of every input file's bytes (a sequence: every regular file
        under its folder, by relative path). ``"stat"``: each file's name, size and mtime.

    Returns
    -------
    hex : str
        64 hex digits. Missing or unreadable inputs hash to a marker, so the hash changes
        once they appear.
    """
    check_choice("hash mode", mode, HASH_MODES)
    h = hashlib.sha256()
    plain = {k: v for k, v in item.options.items() if k not in PATH_KEYS}
    h.update(json.dumps({"kind": item.kind, "options": plain, "paths": sorted(item.inputs)},
                        sort_keys=True).encode())
    for key in sorted(item.inputs):
        path = item.inputs[key]
        h.update(f"\0{key}\0".encode())
        if key == "input" and os.path.isdir(path):
            for rel, full in _walk_files(path):
                h.update(f"{rel}\0{_file_digest(full, mode)}\0".encode("utf-8", "surrogateescape"))
        else:
            h.update(_file_digest(path, mode).encode())
    return h.hexdigest()


# --------------------------------------------------------------------------- results file

def read_results(path):
    """Records of a results file, in order.

    A last line without its newline (a run killed while appending) and lines that are not
    JSON objects with an ``id`` and a ``status`` are ignored (with a warning).

    Parameters
    ----------
    path : str or Path

    Returns
    -------
    records : list of dict
    """
    try:
        data = Path(path).read_bytes()
    except FileNotFoundError:
        return []
    except OSError as exc:
        raise InputError(f"results file {str(path)!r} could not be read ({exc})") from None
    lines = data.split(b"\n")
    if lines and lines[-1]:
        log.warning("%s: ignoring a partial last line (%d bytes)", path, len(lines[-1]))
    records = []
    for no, line in enumerate(lines[:-1], 1):
        if not line.strip():
            continue
        try:
            rec = json.loads(line.decode("utf-8"))
        except (ValueError, RecursionError):
            rec = None
        if not isinstance(rec, dict) or not isinstance(rec.get("id"), str) or \
                rec.get("status") not in ("done", "failed"):
            log.warning("%s line %d is not a result record; ignored", path, no)
            continue
        records.append(rec)
    return records


class _ResultsLog:
    """Append-only JSON lines, each line written with one write() and fsync'd."""

    def __init__(self, path):
        self.path = Path(path)
        if self.path.exists() and not self.path.is_file():
            raise InputError(f"results file {str(self.path)!r} is not a regular file")
        self._repair()
        created = not self.path.exists()
        self.fd = os.open(self.path, os.O_WRONLY | os.O_APPEND | os.O_CREAT, 0o644)
        if created:
            _fsync_dir(self.path.parent)

    def _repair(self):
        """Cut a partial last line so that the next record starts on its own line."""
        try:
            data = self.path.read_bytes()
        except FileNotFoundError:
            return
        if data and not data.endswith(b"\n"):
            keep = data.rfind(b"\n") + 1
            log.warning("%s: cutting a partial last line (%d bytes) left by a killed run",
                        self.path, len(data) - keep)
            with open(self.path, "r+b") as fh:
                fh.truncate(keep)
                fh.flush()
                os.fsync(fh.fileno())

    def append(self, record):
        line = (json.dumps(record, sort_keys=True, default=str) + "\n").encode("utf-8")
        n = os.write(self.fd, line)
        if n != len(line):  # a short write on a full disk: make the tail a partial line
            raise OSError(f"short write to {self.path} ({n} of {len(line)} bytes)")
        os.fsync(self.fd)

    def close(self):
        os.close(self.fd)


def _fsync_dir(path):
    try:
        fd = os.open(path, os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError:
        pass
    finally:
        os.close(fd)


def _latest(records):
    latest = {}
    for rec in records:
        latest[rec["id"]] = rec
    return latest


# --------------------------------------------------------------------------- item process

def _die_with_parent():
    """Linux: get SIGKILL when the parent dies (no-op elsewhere)."""
    if not sys.platform.startswith("linux"):
        return
    try:
        import ctypes
        libc = ctypes.CDLL(None, use_errno=True)
        libc.prctl(1, signal.SIGKILL, 0, 0, 0)  # PR_SET_PDEATHSIG
    except (OSError, AttributeError):
        pass


def _inject_fault(mode):
    """Fail on purpose (the FAULT_ENV test hook)."""
    if mode == "exit":
        os._exit(3)
    if mode == "segv":
        os.kill(os.getpid(), signal.SIGSEGV)
        time.sleep(10)
    if mode == "oom":
        import numpy as np
        hog = []
        for _ in range(64):  # at most 4 GiB, then wait to be killed
            hog.append(np.ones(2 ** 23))
            time.sleep(0.02)
        time.sleep(3600)
    if mode == "hang":
        time.sleep(3600)
    if mode == "raise":
        raise RuntimeError("injected fault")


def serve():
    """Main loop of an item process: run the requested commands one after another.

    Reads one JSON request per line on stdin (``app``, ``argv``, ``log``, optional
    ``fault``), runs ``apps.<app>.main(argv)`` with stdout and stderr sent to the request's
    log file, and answers one JSON line (``rc``, ``error``, ``seconds``, ``clean``) on the
    file descriptor named by ``PCSEG_BATCH_REPLY_FD``. Exits at the end of stdin, and when
    its parent dies.
    """
    import faulthandler
    import importlib
    import traceback

    _die_with_parent()
    if os.getppid() != int(os.environ.get("PCSEG_BATCH_PARENT", os.getppid())):
        os._exit(1)
    threads = int(os.environ.get("PCSEG_BATCH_THREADS", "0") or 0)
    faulthandler.enable()
    reply = os.fdopen(int(os.environ["PCSEG_BATCH_REPLY_FD"]), "w", buffering=1)
    for line in sys.stdin.buffer:
        req = json.loads(line)
        t0 = time.perf_counter()
        log_fd = os.open(req["log"], os.O_WRONLY | os.O_CREAT | os.O_APPEND, 0o644)
        sys.stdout.flush()
        sys.stderr.flush()
        saved = os.dup(1), os.dup(2)
        os.dup2(log_fd, 1)
        os.dup2(log_fd, 2)
        rc, error, clean = 1, None, True
        try:
            if threads:
                import cv2
                cv2.setNumThreads(threads)
            if req.get("fault"):
                _inject_fault(req["fault"])
            rc = importlib.import_module(f"pcseg.apps.{req['app']}").main(req["argv"])
            rc = 0 if rc is None else int(rc)
        except SystemExit as exc:  # argparse
            rc = exc.code if isinstance(exc.code, int) else (0 if exc.code is None else 2)
        except BaseException as exc:  # anything else: the item fails, the process restarts
            traceback.print_exc()
            rc, clean = 1, False
            error = f"{type(exc).__name__}: {exc}"[:500]
        finally:
            sys.stdout.flush()
            sys.stderr.flush()
            os.dup2(saved[0], 1)
            os.dup2(saved[1], 2)
            for fd in (*saved, log_fd):
                os.close(fd)
        reply.write(json.dumps({"rc": rc, "error": error, "clean": clean,
                                "seconds": time.perf_counter() - t0}) + "\n")


def _signal_name(num):
    try:
        return signal.Signals(num).name
    except ValueError:
        return f"signal {num}"


def _rss_mib(pid):
    try:
        with open(f"/proc/{pid}/statm") as fh:
            return int(fh.read().split()[1]) * os.sysconf("SC_PAGE_SIZE") / 2 ** 20
    except (OSError, ValueError, IndexError):
        return 0.0


class _ItemProcess:
    """A supervised item process (see :func:`serve`)."""

    def __init__(self, threads):
        self.threads = threads
        self.items = 0
        read_fd, write_fd = os.pipe()
        env = dict(os.environ, PCSEG_BATCH_REPLY_FD=str(write_fd),
                   PCSEG_BATCH_PARENT=str(os.getpid()), PCSEG_BATCH_THREADS=str(threads or 0))
        if threads:
            env.update({name: str(threads) for name in THREAD_ENV})
        # The item process must find pcseg and apps wherever this process found them.
        root = str(Path(__file__).resolve().parents[2])
        env["PYTHONPATH"] = os.pathsep.join([root, *filter(None, [env.get("PYTHONPATH")])])
        try:
            self.proc = subprocess.Popen(
                [sys.executable, "-c", "from pcseg.batch import serve; serve()"],
                stdin=subprocess.PIPE, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                pass_fds=(write_fd,), env=env, start_new_session=True)
        finally:
            os.close(write_fd)
        self.reply_fd = read_fd
        self.buffer = b""

    def alive(self):
        return self.proc.poll() is None

    def close(self):
        if self.alive():
            self.proc.kill()
        self.proc.wait()
        try:
            self.proc.stdin.close()
        except OSError:
            pass
        os.close(self.reply_fd)

    def run(self, request, timeout_s=None, memory_limit_mb=None):
        """Run one request; returns (rc, error or None, clean)."""
        self.items += 1
        t0 = time.monotonic()
        try:
            self.proc.stdin.write((json.dumps(request) + "\n").encode())
            self.proc.stdin.flush()
        except OSError:
            pass  # died already: reported below
        reason = None
        while True:
            ready, _, _ = select.select([self.reply_fd], [], [], POLL_S)
            if ready:
                chunk = os.read(self.reply_fd, 65536)
                self.buffer += chunk
                if b"\n" in self.buffer:
                    line, self.buffer = self.buffer.split(b"\n", 1)
                    reply = json.loads(line)
                    return reply["rc"], reply.get("error"), reply.get("clean", True)
                if not chunk:
                    break
            if not self.alive():
                break
            if memory_limit_mb:
                rss = _rss_mib(self.proc.pid)
                if rss > memory_limit_mb:
                    reason = (f"out of memory: the item process used {rss:.0f} MiB, over the "
                              f"memory limit of {memory_limit_mb:g} MiB")
                    break
            if timeout_s and time.monotonic() - t0 > timeout_s:
                reason = f"timed out after {timeout_s:g} s"
                break
        if self.alive():
            self.proc.kill()
        rc = self.proc.wait()
        if reason is None:
            if rc < 0:
                reason = f"the item process was killed by {_signal_name(-rc)}"
                if -rc == signal.SIGKILL:
                    reason += " (out of memory? the kernel's OOM killer sends SIGKILL)"
            else:
                reason = f"the item process exited with status {rc} while labeling"
        return (rc if rc != 0 else 1), reason, False


_PROCESS: _ItemProcess | None = None


def _item_process(threads):
    global _PROCESS
    p = _PROCESS
    if p is not None and (not p.alive() or p.threads != threads or p.items >= ITEMS_PER_PROCESS):
        p.close()
        p = None
    if p is None:
        p = _ItemProcess(threads)
    _PROCESS = p
    return p


def _drop_item_process():
    global _PROCESS
    if _PROCESS is not None:
        _PROCESS.close()
        _PROCESS = None


def _log_error(path, limit=500):
    """The error line of an item's log: its last 'error:' line, else its last line."""
    try:
        with open(path, "rb") as fh:
            fh.seek(0, os.SEEK_END)
            fh.seek(max(0, fh.tell() - 65536))
            lines = [ln.strip() for ln in fh.read().decode("utf-8", "replace").splitlines()
                     if ln.strip()]
    except OSError:
        return None
    errors = [ln for ln in lines if "error:" in ln.lower() or "Error" in ln.split(":")[0]]
    line = (errors or lines or [None])[-1]
    return None if line is None else line[:limit]


def _tree_stats(folder):
    files = [p for p in Path(folder).rglob("*") if p.is_file()]
    return len(files), sum(p.stat().st_size for p in files)


def _run_token(out):
    try:
        return (Path(out) / STATE / "run").read_text().strip()
    except OSError:
        return None


def _replace_dir(src, dst, tag):
    """Rename folder ``src`` onto ``dst``, moving an existing ``dst`` away first."""
    old = None
    if dst.exists():
        old = dst.with_name(f".old-{dst.name}-{tag}")
        os.rename(dst, old)
    os.rename(src, dst)
    _fsync_dir(dst.parent)
    if old is not None:
        shutil.rmtree(old, ignore_errors=True)


def run_item(spec):
    """Run one item in this worker's item process and put its folder in place.

    Runs on an engine worker (a pool process or a Ray task). The command writes into
    ``items/.tmp-<id>-<attempt>/``; a done item's folder is renamed to ``items/<id>/``,
    a failed item's log goes to ``failed/<id>/log.txt``.

    Parameters
    ----------
    spec : dict
        Built by :func:`run_batch`: ``id``, ``kind``, ``app``, ``argv``, ``hash``,
        ``out_dir``, ``run``, ``attempt``, ``timeout_s``, ``memory_limit_mb``, ``threads``,
        ``fault`` and the fields copied into the record.

    Returns
    -------
    record : dict
        The result record (``status`` ``"done"`` or ``"failed"``).
    """
    out = Path(spec["out_dir"])
    item_id, attempt = spec["id"], spec["attempt"]
    tmp = out / ITEMS / f".tmp-{item_id}-{attempt[:12]}"
    record = {k: spec[k] for k in ("id", "kind", "hash", "hash_mode", "inputs", "options",
                                   "run", "attempt", "engine")}
    record.update(started=_now(), worker=f"{socket.gethostname()}:{os.getpid()}",
                  frames=0, skipped_frames=0, outputs=None, error=None, exit=None)
    t0 = time.perf_counter()
    try:
        tmp.mkdir(parents=True)
        log_path = tmp / ITEM_LOG
        proc = _item_process(spec.get("threads"))
        rc, error, clean = proc.run({"app": spec["app"], "argv": spec["argv"] + ["--out", str(tmp)],
                                     "log": str(log_path), "fault": spec.get("fault")},
                                    spec.get("timeout_s"), spec.get("memory_limit_mb"))
        if not clean:
            _drop_item_process()
        record["exit"] = rc
        record["seconds"] = time.perf_counter() - t0
        if rc == 0:
            summary = json.loads((tmp / "summary.json").read_text())
            if spec["kind"] == "sequence":
                record["frames"] = int(summary.get("frames_labeled", 0))
                record["skipped_frames"] = len(summary.get("skipped", []))
            else:
                record["frames"] = 1
            files, size = _tree_stats(tmp)
            record["outputs"] = {"dir": f"{ITEMS}/{item_id}", "files": files + 1, "bytes": size,
                                 "summary": f"{ITEMS}/{item_id}/summary.json",
                                 "log": f"{ITEMS}/{item_id}/{ITEM_LOG}"}
            record["status"] = "done"
            record["finished"] = _now()
            write_text(tmp / ITEM_JSON, json.dumps(record, indent=1, default=str) + "\n")
            if _run_token(out) != spec["run"]:
                raise RuntimeError("the batch run that started this item is over; not "
                                   "putting its folder in place")
            _replace_dir(tmp, out / ITEMS / item_id, attempt[:12])
            shutil.rmtree(out / FAILED / item_id, ignore_errors=True)
        else:
            record["status"] = "failed"
            record["error"] = (error if error and not clean else None) or \
                _log_error(log_path) or error or f"exit status {rc}"
            fail = out / FAILED / item_id
            staging = out / FAILED / f".tmp-{item_id}-{attempt[:12]}"
            staging.mkdir(parents=True)
            if log_path.exists():
                os.replace(log_path, staging / ITEM_LOG)
            _replace_dir(staging, fail, attempt[:12])
            record["outputs"] = {"log": f"{FAILED}/{item_id}/{ITEM_LOG}"}
    except Exception as exc:  # the supervisor itself: record it, never lose the item
        record.update(status="failed", error=f"{type(exc).__name__}: {exc}"[:500])
        record.setdefault("seconds", time.perf_counter() - t0)
    finally:
        if tmp.exists():
            shutil.rmtree(tmp, ignore_errors=True)
    record["finished"] = record.get("finished") or _now()
    return record


def _worker_init():
    _die_with_parent()
    signal.signal(signal.SIGINT, signal.SIG_IGN)


# --------------------------------------------------------------------------- engines

def _failed_from_spec(spec, error):
    return {**{k: spec[k] for k in ("id", "kind", "hash", "hash_mode", "inputs", "options",
                                    "run", "attempt", "engine")},
            "status": "failed", "error": error[:500], "frames": 0, "skipped_frames": 0,
            "outputs": None, "exit": None, "started": None, "finished": _now(),
            "seconds": None, "worker": None}


class _LocalEngine:
    name = "local"

    def __init__(self, workers):
        import multiprocessing
        self.workers = workers
        self.capacity = workers
        self._ctx = multiprocessing.get_context("spawn")
        self.pool = self._new_pool()
        self.pending = {}

    def _new_pool(self):
        return cf.ProcessPoolExecutor(max_workers=self.workers, mp_context=self._ctx,
                                      initializer=_worker_init)

    def submit(self, spec):
        self.pending[self.pool.submit(run_item, spec)] = spec

    def wait(self, timeout):
        done, _ = cf.wait(list(self.pending), timeout=timeout, return_when=cf.FIRST_COMPLETED)
        out, broken = [], False
        for fut in done:
            spec = self.pending.pop(fut)
            try:
                out.append((spec, fut.result()))
            except cf.process.BrokenProcessPool as exc:
                broken = True
                out.append((spec, _failed_from_spec(spec, f"the batch worker process died "
                                                          f"({exc})")))
            except Exception as exc:
                out.append((spec, _failed_from_spec(spec, f"{type(exc).__name__}: {exc}")))
        if broken:
            self.pool.shutdown(wait=False, cancel_futures=True)
            self.pool = self._new_pool()
        return out

    def close(self, kill=False):
        if kill:
            for proc in list(getattr(self.pool, "_processes", {}).values()):
                proc.kill()
        self.pool.shutdown(wait=not kill, cancel_futures=True)


class _RayEngine:
    name = "ray"

    def __init__(self, workers, address):
        try:
            import ray
        except ImportError:
            raise InputError("--engine ray needs Ray, which is not installed here; install it "
                             "with: pip install 'pcseg[ray]' (or pip install 'ray>=2.9')") from None
        self.ray = ray
        kwargs = dict(include_dashboard=False, log_to_driver=False, logging_level=logging.WARNING,
                      configure_logging=False)
        try:
            if address:
                ray.init(address=address, **kwargs)
            else:
                ray.init(address="local", num_cpus=workers, **kwargs)
        except (ConnectionError, RuntimeError, ValueError) as exc:
            raise InputError(f"could not start or reach a Ray cluster "
                             f"({'address ' + repr(address) if address else 'local'}): {exc}") \
                from None
        cpus = int(ray.cluster_resources().get("CPU", 1))
        self.capacity = workers or max(1, cpus)
        self.remote = ray.remote(num_cpus=1, max_retries=0)(run_item)
        self.pending = {}

    def submit(self, spec):
        self.pending[self.remote.remote(spec)] = spec

    def wait(self, timeout):
        refs = list(self.pending)
        ready, _ = self.ray.wait(refs, num_returns=len(refs), timeout=timeout, fetch_local=True)
        out = []
        for ref in ready:
            spec = self.pending.pop(ref)
            try:
                out.append((spec, self.ray.get(ref)))
            except Exception as exc:  # WorkerCrashedError, OutOfMemoryError, RayTaskError...
                msg = str(exc).strip().splitlines()
                out.append((spec, _failed_from_spec(
                    spec, f"Ray {type(exc).__name__}: {msg[0] if msg else ''}")))
        return out

    def close(self, kill=False):
        if kill:
            for ref in list(self.pending):
                try:
                    self.ray.cancel(ref, force=True)
                except Exception:
                    pass
        self.ray.shutdown()


# --------------------------------------------------------------------------- driver

@dataclass
class BatchRun:
    """What :func:`run_batch` did.

    Attributes
    ----------
    items : list of Item
        The manifest.
    records : dict of str -> dict
        Latest record per item id (items never run have none).
    ran : list of str
        Ids run this time, in completion order.
    reasons : dict of str -> str
        Why each item was run or kept (``new``, ``inputs or options changed``, ``done``...).
    engine, workers : str, int
    engine_start_s, items_s, wall_s : float
        Seconds to start the engine, to run the items, and in all.
    out : Path
    """

    items: list
    records: dict
    ran: list
    reasons: dict
    engine: str
    workers: int
    engine_start_s: float = 0.0
    items_s: float = 0.0
    wall_s: float = 0.0
    out: Path | None = None
    recovered: list = field(default_factory=list)

    def status(self, item_id):
        rec = self.records.get(item_id)
        return rec["status"] if rec else "pending"

    @property
    def counts(self):
        counts = {"done": 0, "failed": 0, "pending": 0}
        for item in self.items:
            counts[self.status(item.id)] += 1
        return counts

    @property
    def exit_status(self):
        """0 when every item is done, 1 otherwise."""
        return 0 if self.counts["done"] == len(self.items) else 1

    @property
    def items_per_minute(self):
        return 60.0 * len(self.ran) / self.items_s if self.items_s > 0 and self.ran else 0.0

    def rows(self):
        """One row per item: item, kind, status, this run, seconds, frames, error."""
        ran = set(self.ran)
        rows = []
        for item in self.items:
            rec = self.records.get(item.id) or {}
            secs = rec.get("seconds")
            rows.append({"item": item.id, "kind": item.kind, "status": self.status(item.id),
                         "run": "ran" if item.id in ran else self.reasons.get(item.id, ""),
                         "seconds": "" if secs is None else f"{secs:.1f}",
                         "frames": str(rec.get("frames", "")) if rec else "",
                         "error": (rec.get("error") or "").splitlines()[0][:300]
                         if rec.get("error") else ""})
        return rows


COLUMNS = ("item", "kind", "status", "run", "seconds", "frames", "error")


def format_table(rows):
    """The report table as fixed-width text.

    Parameters
    ----------
    rows : list of dict
        :meth:`BatchRun.rows`.
    """
    widths = {c: max([len(c)] + [len(str(r[c])) for r in rows]) for c in COLUMNS}
    line = "  ".join(f"{c:<{widths[c]}}" for c in COLUMNS).rstrip()
    out = [line, "  ".join("-" * widths[c] for c in COLUMNS)]
    for r in rows:
        out.append("  ".join(f"{str(r[c]):<{widths[c]}}" for c in COLUMNS).rstrip())
    return "\n".join(out)


def report_markdown(run):
    """``report.md`` of a :class:`BatchRun`."""
    c = run.counts
    esc = {c: str.maketrans({"|": "\\|"}) for c in COLUMNS}
    lines = [
        "# pcseg batch report", "",
        f"- output: `{run.out}`",
        f"- engine: {run.engine}, {run.workers} worker(s)",
        f"- items: {len(run.items)} ({c['done']} done, {c['failed']} failed, "
        f"{c['pending']} pending); {len(run.ran)} run now, {len(run.recovered)} recovered",
        f"- time: {run.wall_s:.1f} s in all, engine start {run.engine_start_s:.1f} s, "
        f"items {run.items_s:.1f} s ({run.items_per_minute:.1f} items/min)",
        f"- finished: {_now()}", "",
        "| " + " | ".join(COLUMNS) + " |",
        "|" + "|".join("---" for _ in COLUMNS) + "|",
    ]
    for r in run.rows():
        lines.append("| " + " | ".join(str(r[k]).translate(esc[k]) for k in COLUMNS) + " |")
    return "\n".join(lines) + "\n"


class _Lock:
    def __init__(self, folder):
        import fcntl
        folder.mkdir(parents=True, exist_ok=True)
        self.path = folder / "lock"
        self.fd = os.open(self.path, os.O_RDWR | os.O_CREAT, 0o644)
        try:
            fcntl.flock(self.fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            holder = os.pread(self.fd, 64, 0).decode(errors="replace").strip()
            os.close(self.fd)
            raise InputError(f"output folder {str(folder.parent)!r} is in use by another "
                             f"pcseg batch (pid {holder or '?'}); wait for it or pick another "
                             "--out") from None
        os.ftruncate(self.fd, 0)
        os.pwrite(self.fd, f"{os.getpid()}\n".encode(), 0)

    def release(self):
        os.close(self.fd)


def _clean_stale(out):
    """Remove the temporary folders of killed runs (the lock says none is running)."""
    for sub in (ITEMS, FAILED):
        folder = out / sub
        if not folder.is_dir():
            continue
        for p in folder.iterdir():
            if p.name.startswith((".tmp-", ".old-")):
                log.info("removing %s left by an interrupted run", p)
                shutil.rmtree(p, ignore_errors=True)


def _read_item_json(folder):
    try:
        rec = json.loads((folder / ITEM_JSON).read_text())
    except (OSError, ValueError, RecursionError):
        return None
    return rec if isinstance(rec, dict) and rec.get("status") == "done" else None


def _parse_faults(text):
    faults = {}
    for part in filter(None, (text or "").split(",")):
        key, _, mode = part.partition("=")
        faults[key.strip()] = mode.strip()
    return faults


def _hash_all(items, mode):
    with cf.ThreadPoolExecutor(max_workers=min(8, len(items))) as ex:
        return dict(zip((i.id for i in items), ex.map(lambda i: item_hash(i, mode), items)))


def run_batch(items, out, engine="local", workers=None, address=None, retry_failed=False,
              hash_mode="content", timeout_s=None, memory_limit_mb=None, threads=None,
              progress=True, faults=None):
    """Run the items of a manifest that need running and record every outcome.

    Parameters
    ----------
    items : list of Item
        From :func:`read_manifest`.
    out : str or Path
        Batch output folder (created).
    engine : str
        ``"local"`` (process pool) or ``"ray"``.
    workers : int, optional
        Items run at once; default: the CPU count (with ``address``: the cluster's CPUs).
    address : str, optional
        Ray cluster to connect to (``engine="ray"``); default: a local cluster for the run.
    retry_failed : bool
        Run only the items whose last record is ``failed``.
    hash_mode : str
        ``"content"`` or ``"stat"`` (see :func:`item_hash`).
    timeout_s : float, optional
        An item running longer fails.
    memory_limit_mb : float, optional
        An item process whose resident memory exceeds this fails.
    threads : int, optional
        Threads per item (OpenMP, numba, OpenCV); default: CPUs / workers, 1 on a cluster.
    progress : bool
        tqdm progress bars (items, and frames) on stderr.
    faults : dict of str -> str, optional
        Test hook (item id -> exit, segv, oom, hang or raise); default from
        ``$PCSEG_BATCH_FAULT``.

    Returns
    -------
    BatchRun
    """
    t_start = time.perf_counter()
    check_choice("engine", engine, ENGINES)
    check_choice("hash mode", hash_mode, HASH_MODES)
    if address and engine != "ray":
        raise InputError("--address is a Ray cluster address; it needs --engine ray")
    for name, value in (("workers", workers), ("threads", threads)):
        if value is not None and (isinstance(value, bool) or not isinstance(value, int) or value < 1):
            raise InputError(f"{name} is {value!r}; expected an integer >= 1")
    for name, value in (("timeout", timeout_s), ("memory limit", memory_limit_mb)):
        if value is not None and not (isinstance(value, (int, float)) and value > 0
                                      and math.isfinite(value)):
            raise InputError(f"{name} is {value!r}; expected a positive number")
    if not items:
        raise InputError("the batch has no items")
    faults = _parse_faults(os.environ.get(FAULT_ENV)) if faults is None else faults
    out = Path(out).absolute()
    if out.exists() and not out.is_dir():
        raise InputError(f"--out {str(out)!r} is a file; expected a folder")
    cpus = os.cpu_count() or 1
    n_workers = workers or (None if address else cpus)
    if threads is None:
        threads = 1 if address else max(1, cpus // (n_workers or 1))

    out.mkdir(parents=True, exist_ok=True)
    lock = _Lock(out / STATE)
    results = None
    eng = None
    try:
        _clean_stale(out)
        results = _ResultsLog(out / RESULTS)
        records = _latest(read_results(out / RESULTS))
        hashes = _hash_all(items, hash_mode)
        run_id = uuid.uuid4().hex
        write_text(out / STATE / "run", run_id + "\n")

        # Adopt item folders that a killed run put in place but did not record.
        recovered = []
        for item in items:
            found = _read_item_json(out / ITEMS / item.id)
            prev = records.get(item.id)
            if found and found.get("id") == item.id and \
                    (prev is None or (prev.get("attempt") != found.get("attempt")
                                      and str(found.get("finished", "")) > str(prev.get("finished", "")))):
                found["recovered"] = True
                results.append(found)
                records[item.id] = found
                recovered.append(item.id)
                log.info("%s: adopted items/%s, finished by an interrupted run", item.id, item.id)

        todo, reasons = [], {}
        for item in items:
            prev, h = records.get(item.id), hashes[item.id]
            folder_ok = prev is not None and prev["status"] == "done" and \
                (_read_item_json(out / ITEMS / item.id) or {}).get("attempt") == prev.get("attempt")
            if retry_failed:
                run = prev is not None and prev["status"] == "failed"
                reason = "retry failed" if run else ("kept" if prev and prev["status"] == "done"
                                                     else "not run (--retry-failed)")
            elif prev is None:
                run, reason = True, "new"
            elif prev.get("hash") != h:
                run, reason = True, "inputs or options changed"
            elif prev["status"] == "done":
                run, reason = (False, "kept") if folder_ok else (True, "output folder missing")
            else:
                run, reason = False, "kept (failed before; --retry-failed reruns it)"
            reasons[item.id] = reason
            if run:
                todo.append(item)
        log.info("%d items: %d to run, %d kept", len(items), len(todo), len(items) - len(todo))

        specs = []
        for item in todo:
            specs.append({"id": item.id, "kind": item.kind, "app": item.app,
                          "argv": item.argv(), "hash": hashes[item.id], "hash_mode": hash_mode,
                          "inputs": item.inputs, "options": item.options,
                          "out_dir": str(out), "run": run_id, "attempt": uuid.uuid4().hex,
                          "engine": engine, "timeout_s": timeout_s,
                          "memory_limit_mb": memory_limit_mb, "threads": threads,
                          "fault": faults.get(item.id)})
        ran = []
        t_engine = time.perf_counter()
        engine_start_s = items_s = 0.0
        if specs:
            eng = _LocalEngine(n_workers) if engine == "local" else _RayEngine(n_workers, address)
            n_workers = eng.capacity
            engine_start_s = time.perf_counter() - t_engine
            t_items = time.perf_counter()
            ran = _drive(eng, specs, results, records, out, progress)
            items_s = time.perf_counter() - t_items
            eng.close()
            eng = None
        run = BatchRun(items, {i.id: records[i.id] for i in items if i.id in records}, ran,
                       reasons, engine, n_workers or 0, engine_start_s, items_s,
                       time.perf_counter() - t_start, out, recovered)
        write_text(out / REPORT, report_markdown(run))
        return run
    finally:
        if results is not None:  # a worker that outlives the run must not commit anything
            write_text(out / STATE / "run", "stopped\n")
        if eng is not None:  # interrupted: stop the workers, drop their temporary folders
            eng.close(kill=True)
            _clean_stale(out)
        if results is not None:
            results.close()
        lock.release()


def _drive(eng, specs, results, records, out, progress):
    """Submit ``specs`` keeping the engine full; record results as they arrive."""
    from tqdm import tqdm
    from tqdm.contrib.logging import logging_redirect_tqdm
    with logging_redirect_tqdm():
        return _drive_loop(tqdm, eng, specs, results, records, out, progress)


def _drive_loop(tqdm, eng, specs, results, records, out, progress):
    queue = list(specs)
    ran = []
    bar = tqdm(total=len(specs), unit="item", desc="pcseg batch", file=sys.stderr,
               disable=not progress, position=0)
    fbar = tqdm(unit="frame", desc="frames", file=sys.stderr, disable=not progress, position=1)
    frames_done = 0
    try:
        while queue or eng.pending:
            while queue and len(eng.pending) < eng.capacity:
                eng.submit(queue.pop(0))
            for spec, rec in eng.wait(POLL_S):
                results.append(rec)
                records[rec["id"]] = rec
                ran.append(rec["id"])
                frames_done += int(rec.get("frames") or 0)
                bar.update(1)
                if rec["status"] == "failed":
                    log.warning("%s failed: %s", rec["id"], rec.get("error"))
                    bar.set_postfix(failed=sum(records[i]["status"] == "failed" for i in ran))
                else:
                    log.info("%s done (%d frames, %.1f s)", rec["id"], rec.get("frames", 0),
                             rec.get("seconds") or 0)
            if progress:
                running = 0
                for tmp in (out / ITEMS).glob(".tmp-*/labels"):
                    try:
                        running += len(os.listdir(tmp))
                    except OSError:
                        pass
                if frames_done + running != fbar.n:
                    fbar.n = frames_done + running
                    fbar.refresh()
    finally:
        fbar.close()
        bar.close()
    return ran
