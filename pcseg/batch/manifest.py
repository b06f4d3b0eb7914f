"""The manifest of a batch: items (frames and sequences) with their options, validated.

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
              ... The keys and their types and valid values are the declared options
              of :mod:`pcseg.pipeline.options` (``manifest=True``).

Empty cells (CSV) and ``null`` (JSON) leave an option at the command's default. Relative
paths are relative to the manifest's folder. A manifest that does not parse, an unknown
key (the message lists the valid ones), a value of the wrong type, a number outside the
option's valid range (the same ranges as the command line), an unknown choice
(solver, clique, format, edges, labels), a missing required key or a repeated id raises
:class:`pcseg.errors.InputError` naming the line, before anything is written. Problems
with the input files themselves (missing, corrupt, bad intrinsics) are not manifest errors:
the item fails with the command's message and the batch goes on.
"""

from __future__ import annotations

import csv
import hashlib
import io
import json
import math
import os
import re
import stat
from collections.abc import Iterable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from pcseg.errors import InputError, check_choice
from pcseg.pipeline.options import Option, options_of

__all__ = ["BatchItem", "read_manifest", "parse_defaults", "manifest_options", "KINDS",
           "KIND_COMMANDS", "PATH_KEYS", "ID_RE"]

#: Item kinds and the command (job) that labels each.
KIND_COMMANDS = {"frame": "label", "sequence": "sequence"}
KINDS = tuple(KIND_COMMANDS)

ID_RE = re.compile(r"[A-Za-z0-9][A-Za-z0-9._-]{0,127}")
MANIFEST_MAX_BYTES = 64 * 2 ** 20
VALUE_MAX_CHARS = 4096
INT_MAX = 2 ** 63

#: Manifest keys holding paths: resolved against the manifest folder and hashed by content.
PATH_KEYS = ("input", "color", "depth", "intrinsics", "model", "prev_labels")


def manifest_options() -> dict[str, dict[str, Option]]:
    """The manifest keys of each item kind: the declared options of its command.

    Returns
    -------
    options : dict of str -> dict of str -> Option
        ``"frame"`` (``pcseg label``) and ``"sequence"`` (``pcseg sequence``); the options
        the batch sets itself (``out``, ``no_progress``) are left out.
    """
    return {kind: {name: o for name, o in options_of(command).items() if o.manifest}
            for kind, command in KIND_COMMANDS.items()}


_TRUE = {"1", "true", "yes", "y", "on"}
_FALSE = {"0", "false", "no", "n", "off"}


def _convert(value: Any, spec: Option, where: str) -> Any:
    """A manifest value as the option's type; InputError naming ``where`` otherwise."""
    what = f"{where}: {spec.name} is {value!r}"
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


def _check_text(value: str, where: str, key: str) -> None:
    if len(value) > VALUE_MAX_CHARS:
        raise InputError(f"{where}: {key} is {len(value)} characters long; expected at most "
                         f"{VALUE_MAX_CHARS}")
    bad = next((c for c in value if c in "\x00\r\n"), None)
    if bad is not None:
        raise InputError(f"{where}: {key} {value[:60]!r} contains the control character "
                         f"{bad!r}; expected a single line of text")


def _norm_key(key: Any) -> str:
    return str(key).strip().lower().replace("-", "_")


def parse_defaults(pairs: Iterable[str] | None) -> dict[str, str]:
    """``KEY=VALUE`` strings (``pcseg batch --set``) as a dict of option defaults.

    Parameters
    ----------
    pairs : list of str

    Returns
    -------
    defaults : dict of str -> str
        Validated against each item's kind by :func:`read_manifest`.
    """
    specs = manifest_options()
    valid = sorted(set(specs["frame"]) | set(specs["sequence"]))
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


# --------------------------------------------------------------------------- items

@dataclass
class BatchItem:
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
    options: dict[str, Any]
    where: str = ""

    @property
    def app(self) -> str:
        """The command (job) that labels this item: ``"label"`` or ``"sequence"``."""
        return KIND_COMMANDS[self.kind]

    @property
    def inputs(self) -> dict[str, str]:
        """dict of str -> str: the path-valued keys of the item."""
        return {k: self.options[k] for k in PATH_KEYS if k in self.options}

    def job_options(self) -> dict[str, Any]:
        """The options of the item's job (:func:`pcseg.pipeline.jobs.run_job`)."""
        if self.kind == "sequence":
            return {**self.options, "no_progress": True}
        return dict(self.options)

    def argv(self, out: str | Path | None = None) -> list[str]:
        """The equivalent command line: ``pcseg label`` / ``pcseg sequence`` arguments that
        run this item by hand.

        Parameters
        ----------
        out : str or Path, optional
            Output folder; ``--out`` is appended when given.

        Returns
        -------
        argv : list of str
            The arguments after ``pcseg label`` / ``pcseg sequence``.
        """
        specs = manifest_options()[self.kind]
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


def _read_text(path: str | Path) -> str:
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


def _manifest_format(path: str | Path, text: str) -> str:
    suffix = Path(path).suffix.lower()
    if suffix == ".csv":
        return "csv"
    if suffix in (".jsonl", ".ndjson", ".json"):
        return "json"
    first = next((ln.strip() for ln in text.splitlines()
                  if ln.strip() and not ln.strip().startswith("#")), "")
    return "json" if first[:1] in ("{", "[") else "csv"


def _json_rows(name: str, text: str) -> list[tuple[str, Any]]:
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


def _csv_rows(name: str, text: str) -> list[tuple[str, dict[str, str]]]:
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


def _default_id(kind: str, options: dict[str, Any]) -> str:
    main = options["input"] if kind == "sequence" else options["color"]
    stem = Path(main).name if kind == "sequence" else Path(main).stem
    stem = re.sub(r"[^A-Za-z0-9._-]", "_", stem).lstrip("._-")[:60] or "item"
    digest = hashlib.sha1("\0".join([kind, *(options[k] for k in ("input", "color", "depth")
                                            if k in options)]).encode()).hexdigest()[:8]
    return f"{stem}-{digest}"


def _make_item(where: str, row: dict[str, Any], base: Path,
               defaults: dict[str, str] | None) -> BatchItem:
    specs = manifest_options()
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
    for key, value in opts.items():
        # The ranges of the command line (the declared table): ``rounds: 1e18`` is refused
        # here, with the line, before anything runs.
        check = getattr(valid[key], "check_value", None)
        if check is not None:
            try:
                check(value)
            except InputError as exc:
                raise InputError(f"{where}: {exc}") from None
        choices = valid[key].valid_choices()
        if choices is not None:
            try:
                check_choice(key, value, choices)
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
    return BatchItem(item_id.strip(), kind, opts, where)


def read_manifest(path: str | Path, defaults: dict[str, str] | None = None) -> list[BatchItem]:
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
    items : list of BatchItem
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
