"""The options of a labeling job, declared once: :data:`OPTIONS`.

Each :class:`Option` is one option of ``pcseg label`` (one frame) or ``pcseg sequence``
(one sequence), or of both: its name, type, default, help text, valid values and where it
appears in ``--help``. Everything that handles these options is derived from this table:

- the argument parsers of the two commands (``pcseg.apps.common.command_parser``);
- the jobs of :mod:`pcseg.pipeline.jobs`, which take the options as a mapping
  (:func:`resolve` fills in the defaults);
- the manifest keys of ``pcseg batch`` and their validation (:mod:`pcseg.batch.manifest`).

An option's name is its long flag without the dashes, ``_`` for ``-`` (``depth_scale`` for
``--depth-scale``); it is also the manifest key and the job's option key. The defaults of
the model options are :class:`~pcseg.pipeline.config.LabelConfig`'s. What some options
mean together is here too: :func:`label_config` (the model options as a ``LabelConfig``),
:func:`check_labels_options` (``labels`` / ``model`` / ``max_walls``) and
:func:`intrinsics_from_options` (``intrinsics`` or ``fx fy cx cy``).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from types import SimpleNamespace
from typing import Any

from pcseg.errors import InputError
from pcseg.pipeline.config import PRESETS, LabelConfig

__all__ = ["Option", "OPTIONS", "COMMANDS", "LABEL_MODES", "OUT", "MAX_PIXELS",
           "SEQUENCE_MAX_WALLS", "options_of",
           "resolve", "check_option_values", "label_config", "check_labels_options",
           "intrinsics_from_options"]

#: The commands whose options are declared here: one frame, one sequence, one map of a
#: sequence (``pcseg map``: the sequence's input options, its own output options).
COMMANDS = ("label", "sequence", "map")
#: What the labels are: unsupervised segments (or the classes of a trained model), or the
#: structure labels (floor, ceiling, one per wall direction, other) from gravity.
LABEL_MODES = ("segments", "structure")
#: The output folder: an option of both commands, but a job's own argument.
OUT = "out"
#: Default of ``pcseg sequence --max-walls`` (``pcseg label`` and ``pcseg map``: 4).
SEQUENCE_MAX_WALLS = 8
#: Default of ``--max-pixels``: the largest image (width x height) read, checked from the
#: file's header before decoding.
MAX_PIXELS = 40_000_000


def _solvers() -> tuple[str, ...]:
    from pcseg.crf.solvers import SOLVERS
    return tuple(SOLVERS)


def _edge_modes() -> tuple[str, ...]:
    from pcseg.crf.features import EDGE_MODES
    return tuple(EDGE_MODES)


def _clique_modes() -> tuple[str, ...]:
    from pcseg.temporal import CLIQUE_MODES
    return tuple(CLIQUE_MODES)


def _formats() -> tuple[str, ...]:
    from pcseg.io import FORMATS
    return tuple(FORMATS)


def _label_modes() -> tuple[str, ...]:
    return LABEL_MODES


@dataclass(frozen=True)
class Option:
    """One option of ``pcseg label`` and / or ``pcseg sequence``.

    Attributes
    ----------
    name : str
        Python name: the long flag without dashes, ``_`` for ``-``; the manifest key.
    type : type
        ``bool`` (a flag, default False), ``int``, ``float`` or ``str``.
    default : object
        The value when the option is not given (None: not given).
    help : str
        ``--help`` text; ``{choices}`` stands for the valid values.
    commands : tuple of str
        ``"label"`` and / or ``"sequence"``.
    group : str or None
        ``--help`` section (``"input"``, ``"model"``, ``"output"``); None: the main list.
    required : bool
    positional : bool
        A positional argument (the sequence folder) instead of a ``--flag``.
    choices : callable or None
        Returns the valid values besides the default (imported when asked: the lists live
        with the code that implements them).
    metavar : str or None
        The value's name in ``--help``.
    manifest : bool
        A key of a ``pcseg batch`` manifest; False for the options the batch sets itself
        (``out``, ``no_progress``).
    minimum, maximum : float or None
        Valid range of a number option, inclusive (None: unbounded on that side). Float
        options must also be finite. Shown in ``--help`` and checked before any work by
        :func:`check_option_values` (command line and manifests alike).
    above : float or None
        Exclusive lower bound instead of ``minimum`` (``depth_scale`` > 0).
    """

    name: str
    type: type
    default: Any = None
    help: str = ""
    commands: tuple[str, ...] = COMMANDS
    group: str | None = None
    required: bool = False
    positional: bool = False
    choices: Callable[[], tuple[str, ...]] | None = None
    metavar: str | None = None
    manifest: bool = True
    minimum: float | None = None
    maximum: float | None = None
    above: float | None = None

    @property
    def flag(self) -> str | None:
        """The command-line option (``--depth-scale``); None for a positional argument."""
        return None if self.positional else "--" + self.name.replace("_", "-")

    def valid_choices(self) -> tuple[str, ...] | None:
        """The valid values (the default first when it is not one of :attr:`choices`), or
        None when any value of the type is valid."""
        if self.choices is None:
            return None
        values = self.choices()
        if self.default is not None and self.default not in values:
            values = (self.default, *values)
        return values

    def help_text(self) -> str:
        """:attr:`help` with ``{choices}`` filled in, and the valid range of a number."""
        text = self.help
        if "{choices}" in text:
            text = text.replace("{choices}", ", ".join(self.choices() if self.choices else ()))
        valid = self.range_text()
        return f"{text} [{valid}]" if valid else text

    def range_text(self) -> str:
        """The valid values of a number option (``"1..64"``, ``"> 0, <= 1e+06"``); empty
        for the other options. Float options must be finite as well."""
        if self.type not in (int, float):
            return ""
        def fmt(v: float) -> str:
            return str(int(v)) if self.type is int else f"{v:g}"
        if self.minimum is not None and self.maximum is not None and self.above is None:
            return f"{fmt(self.minimum)}..{fmt(self.maximum)}"
        parts = []
        if self.above is not None:
            parts.append(f"> {fmt(self.above)}")
        elif self.minimum is not None:
            parts.append(f">= {fmt(self.minimum)}")
        if self.maximum is not None:
            parts.append(f"<= {fmt(self.maximum)}")
        return ", ".join(parts)

    def check_value(self, value: Any) -> Any:
        """``value`` if it is valid for this option; InputError otherwise.

        Parameters
        ----------
        value : object
            None (not given) is always valid. A number option takes an ``int`` (also for a
            float option) or a ``float``, never a ``bool``, within the range.

        Returns
        -------
        value : object

        Raises
        ------
        InputError
            Naming the option's flag, the value and the valid range.
        """
        if value is None or self.type not in (int, float):
            return value
        name = self.flag or self.name
        kinds = (int,) if self.type is int else (int, float)
        expected = f"{'an integer' if self.type is int else 'a finite number'} in " \
                   f"{self.range_text()}"
        if isinstance(value, bool) or not isinstance(value, kinds):
            raise InputError(f"{name} is {value!r}; expected {expected}")
        try:
            number = float(value)
        except OverflowError:  # an int beyond float: beyond every range here
            number = math.inf
        ok = math.isfinite(number)
        if self.above is not None:
            ok = ok and number > self.above
        if self.minimum is not None:
            ok = ok and number >= self.minimum
        if self.maximum is not None:
            ok = ok and number <= self.maximum
        if not ok:
            raise InputError(f"{name} is {value!r}; expected {expected}")
        return value


_CONFIG = {f.name: f.default for f in dataclasses.fields(LabelConfig)}
_LABEL, _SEQUENCE, _MAP = ("label",), ("sequence",), ("map",)
#: A sequence read and labeled: ``pcseg sequence`` and ``pcseg map``.
_READ = ("sequence", "map")

#: Every option, in ``--help`` order (per command: the options listed for it, in order).
OPTIONS: tuple[Option, ...] = (
    # ---- pcseg label: the frame's files
    Option("color", str, help="colour image (PNG, JPEG, PPM)", commands=_LABEL,
           group="input", required=True),
    Option("depth", str, help="depth image (16-bit PNG/PGM or float .npy)", commands=_LABEL,
           group="input", required=True),
    Option("depth_scale", float, 1000.0, commands=_LABEL, group="input", above=0, maximum=1e6,
           help="stored depth units per metre (1000 mm, 5000 TUM, 10000 NYU labeled)"),
    Option("depth_max", float, 10.0, commands=_LABEL, group="input", metavar="DEPTH_MAX_M",
           above=0, maximum=1000, help="depths beyond this many metres are invalid"),
    Option("byteswap", bool, commands=_LABEL, group="input",
           help="swap the bytes of 16-bit depth (NYU raw little-endian PGM)"),
    Option("invalid_depth", str, commands=_LABEL, group="input", metavar="VALUES",
           help="stored depth samples that are holes, comma-separated (default 0,65535)"),
    Option("intrinsics", str, help="Open3D PinholeCameraIntrinsic JSON", commands=_LABEL,
           group="input"),
    *(Option(name, float, help=f"{name} in pixels (instead of --intrinsics)", commands=_LABEL,
             group="input", minimum=-1e6, maximum=1e6) for name in ("fx", "fy", "cx", "cy")),
    Option("prev_labels", str, commands=_LABEL, group="input",
           help="labels.png of the previous frame, for the inter-frame term (beta3)"),
    # ---- pcseg sequence: the sequence folder and how to read it
    Option("input", str, help="sequence folder", commands=_READ, required=True,
           positional=True),
    Option("format", str, "auto", help="layout: auto or one of {choices}", commands=_READ,
           choices=_formats),
    Option("intrinsics", str, help="intrinsics JSON overriding the layout's",
           commands=_READ),
    Option("depth_scale", float, help="depth units per metre (folders format)",
           commands=_READ, above=0, maximum=1e6),
    Option("depth_max", float, 10.0, commands=_READ, metavar="DEPTH_MAX_M",
           above=0, maximum=1000, help="depths beyond this many metres are invalid"),
    Option("invalid_depth", str, commands=_READ, metavar="VALUES",
           help="stored depth samples that are holes, comma-separated (default 0,65535)"),
    Option("color_glob", str, help="colour file glob (folders format)", commands=_READ),
    Option("depth_glob", str, help="depth file glob (folders format)", commands=_READ),
    Option("clique", str, "warped", help="inter-frame cliques: {choices}", commands=_READ,
           choices=_clique_modes),
    Option("no_poses", bool, commands=_READ,
           help="estimate motion by RGB-D odometry even when the layout has poses"),
    Option("start", int, 0, help="first frame index", commands=_READ, minimum=0,
           maximum=10 ** 9),
    Option("max_frames", int, help="label at most this many frames", commands=_READ,
           minimum=1, maximum=10 ** 9),
    Option("later_rounds", int, 1, help="unsupervised rounds for frames after the first",
           commands=_READ, minimum=1, maximum=100),
    # ---- both: how much may be read
    Option("max_pixels", int, MAX_PIXELS, group="input", minimum=1, maximum=10 ** 10,
           help="largest image read (width x height, from the file's header before "
                "decoding)"),
    # ---- both: the model (defaults: LabelConfig's, the paper's)
    Option("labels", str, "segments", group="model", choices=_label_modes,
           commands=_LABEL + _SEQUENCE,
           help="segments (unsupervised or --model classes) or structure (floor, "
                "ceiling, one label per wall direction, other; from gravity)"),
    Option("labels", str, "structure", group="model", choices=_label_modes, commands=_MAP,
           help="structure (floor, ceiling, wall-1..wall-N, other; the layout decided on the "
                "map) or segments (unsupervised or --model classes)"),
    Option("max_walls", int, 4, group="model", minimum=1, maximum=16, commands=_LABEL + _MAP,
           help="most wall directions (wall-1..wall-N) with --labels structure"),
    # A sequence adds the wall directions it comes to see: a room with cut corners has 5 or
    # 6, and at 4 the rest stayed `other` (README, "Labeling a sequence").
    Option("max_walls", int, SEQUENCE_MAX_WALLS, group="model", minimum=1, maximum=16,
           commands=_SEQUENCE,
           help="most wall directions (wall-1..wall-N) with --labels structure, as the "
                "sequence comes to see them"),
    Option("preset", str, _CONFIG["preset"], group="model", choices=lambda: tuple(PRESETS),
           help="parameters: {choices} (default: the Gaussian unaries tempered, chosen on "
                "validation data; paper: Hamedani & Harati's scale); options given win"),
    Option("unary_temperature", float, None, group="model", above=0, maximum=1e6,
           help="divide the Gaussian class-model unaries by this (default: the preset's, "
                f"{PRESETS['default']['unary_temperature']:g}; paper 1)"),
    Option("solver", str, _CONFIG["solver"], help="icm or expansion", group="model",
           choices=_solvers),
    Option("segments", int, _CONFIG["segments"], help="unsupervised segments K", group="model",
           minimum=1, maximum=64),
    Option("model", str, help="class model (from pcseg train) instead of segments; with "
           "--labels structure, a structure prior (pcseg train --structure-prior W)",
           group="model"),
    Option("levels", int, _CONFIG["levels"], help="pyramid levels (1 = single scale)",
           group="model", minimum=1, maximum=8),
    Option("warm_levels", int, _CONFIG["warm_levels"], group="model", minimum=1, maximum=8,
           help="pyramid levels for frames with the previous frame's labels "
                "(default: 1 for sequences and maps with --labels structure, else --levels; "
                "1 is the fastest: pcseg bench, 640x480, one core, quiet, about 38 ms a frame "
                "against 40 at 3 levels)"),
    Option("beta", float, _CONFIG["beta"], help="region Potts weight", group="model",
           minimum=0, maximum=1e6),
    Option("beta2", float, _CONFIG["beta2"], help="inter-scale weight", group="model",
           minimum=0, maximum=1e6),
    Option("beta3", float, _CONFIG["beta3"], help="inter-frame weight", group="model",
           minimum=0, maximum=1e6),
    Option("eps", float, _CONFIG["eps"], group="model", minimum=0, maximum=1e6,
           help="relative Potts weight across an edge-region boundary"),
    Option("edges", str, _CONFIG["edges"], help="region edges: both, color, normal, none",
           group="model", choices=_edge_modes),
    Option("pairwise", str, _CONFIG["pairwise"], group="model",
           help="pairwise model: region (eq. 8), potts (eq. 5), convexity (Lai), "
                "plane (Guan)"),
    Option("rounds", int, _CONFIG["rounds"], help="unsupervised solve / re-estimate rounds",
           group="model", minimum=1, maximum=100),
    Option("seed", int, _CONFIG["seed"], help="k-means seed", group="model", minimum=0,
           maximum=2 ** 32 - 1),
    # ---- output
    Option(OUT, str, help="output folder", group="output", required=True, manifest=False),
    Option("overwrite", bool, group="output", manifest=False,
           help="replace OUT even if it is a non-empty folder that is not a pcseg output "
                "(an earlier pcseg output is always replaced as a whole)"),
    Option("per_region", bool, commands=_LABEL, group="output",
           help="also write one PLY per connected labeled region into OUT/regions/"),
    Option("min_region_points", int, 500, commands=_LABEL, group="output", minimum=1,
           maximum=10 ** 9, help="smallest region written by --per-region"),
    Option("every", int, 0, commands=_READ, group="output", minimum=0, maximum=10 ** 9,
           help="write overlay.png and cloud.ply for every N-th frame (0: none)"),
    Option("no_render", bool, commands=_LABEL, group="output",
           help="skip the offscreen render.png (and views.png)"),
    Option("no_render", bool, commands=_SEQUENCE, group="output",
           help="skip the render of the last frame"),
    Option("no_progress", bool, help="no progress bar", commands=_READ, group="output",
           manifest=False),
    # ---- pcseg map: the voxel map and its files
    Option("voxel_size", float, 0.02, commands=_MAP, group="map", metavar="METRES",
           minimum=0.002, maximum=0.5, help="voxel edge of the TSDF map"),
    Option("sdf_trunc", float, None, commands=_MAP, group="map", metavar="METRES",
           above=0, maximum=5, help="TSDF truncation distance (default: 4 voxels)"),
    Option("fuse_every", int, 2, commands=_MAP, group="map", minimum=1, maximum=10 ** 6,
           help="label and fuse every N-th frame and the last (keyframes); the frames "
                "between are skipped unread, odometry runs from keyframe to keyframe"),
    Option("label_stride", int, None, commands=_MAP, group="map", minimum=1, maximum=64,
           help="label votes from every N-th pixel (default: about one a voxel at 2.5 m; "
                "4 for 640x480 at 2 cm)"),
    Option("weight_threshold", float, 1.0, commands=_MAP, group="map", minimum=0,
           maximum=1e6, help="voxels seen by fewer frames are left out of the mesh"),
    Option("ply_colors", str, "photo", commands=COMMANDS, group="output",
           choices=lambda: ("labels",),
           help="vertex colours of the PLY files: photo (the colour image; fused RGB in "
                "a map) or labels (pcseg's label palette)"),
    Option("no_render", bool, commands=_MAP, group="output",
           help="skip the offscreen views.png"),
)


def options_of(command: str) -> dict[str, Option]:
    """The options of one command, by name, in ``--help`` order.

    Parameters
    ----------
    command : {"label", "sequence"}

    Returns
    -------
    options : dict of str -> Option
    """
    if command not in COMMANDS:
        raise ValueError(f"unknown command {command!r}; expected one of {COMMANDS}")
    return {o.name: o for o in OPTIONS if command in o.commands}


def resolve(command: str, options: Mapping[str, Any]) -> SimpleNamespace:
    """A job's options with the defaults filled in.

    Parameters
    ----------
    command : {"label", "sequence"}
    options : mapping of str -> object
        Option names (:attr:`Option.name`) to values of the option's type; ``out`` is the
        job's own argument and not one of them.

    Returns
    -------
    SimpleNamespace
        One attribute per option of the command (except ``out``).

    Raises
    ------
    InputError
        For an unknown option, a missing required one or a value out of its range
        (:func:`check_option_values`).
    """
    known = {name: o for name, o in options_of(command).items() if name != OUT}
    unknown = sorted(set(options) - set(known))
    if unknown:
        raise InputError(f"unknown option {unknown[0]!r} of pcseg {command}; valid options: "
                         f"{', '.join(known)}")
    missing = [name for name, o in known.items() if o.required and options.get(name) is None]
    if missing:
        raise InputError(f"pcseg {command} needs {', '.join(missing)}")
    values = {name: (False if o.type is bool else o.default) for name, o in known.items()}
    values.update(options)
    check_option_values(values, command)
    return SimpleNamespace(**values)


def check_option_values(values: Mapping[str, Any], command: str | None = None) -> None:
    """Every value of ``values`` is valid for its option (type and range).

    The one check of the number options, before any work: the commands (through
    :func:`resolve`) and ``pcseg batch`` manifests share it.

    Parameters
    ----------
    values : mapping of str -> object
        Option names to values; names that are not options of ``command`` (or of any
        command) are left to the caller. None means not given.
    command : {"label", "sequence"}, optional
        Whose declarations to use; default: the first declaration of each name.

    Raises
    ------
    InputError
        For the first invalid value: its flag, the value and the valid range.
    """
    declared: dict[str, Option] = {}
    for o in (options_of(command).values() if command else OPTIONS):
        declared.setdefault(o.name, o)
    for name, value in values.items():
        if name in declared:
            declared[name].check_value(value)


def label_config(options: Any) -> LabelConfig:
    """The :class:`LabelConfig` of the model options.

    Parameters
    ----------
    options : object
        With the model options as attributes (an argparse Namespace, :func:`resolve`'s).

    Returns
    -------
    LabelConfig

    Raises
    ------
    InputError
        For a value out of range (LabelConfig's checks).
    """
    o = options
    return LabelConfig(beta=o.beta, beta2=o.beta2, beta3=o.beta3, eps=o.eps,
                       segments=o.segments, levels=o.levels, solver=o.solver,
                       rounds=o.rounds, edges=o.edges, pairwise=o.pairwise,
                       warm_levels=o.warm_levels, seed=o.seed,
                       preset=getattr(o, "preset", "default"),
                       unary_temperature=getattr(o, "unary_temperature", None))


def check_labels_options(options: Any) -> None:
    """``labels`` is a known mode, does not clash with ``model``, and ``max_walls`` >= 1.

    Parameters
    ----------
    options : object
        With ``labels``, ``model`` and ``max_walls`` attributes.

    Raises
    ------
    InputError
    """
    from pcseg.errors import check_choice
    check_choice("--labels mode", options.labels, LABEL_MODES)
    from os import PathLike
    if options.labels == "structure" and options.model and \
            isinstance(options.model, (str, PathLike)):
        from pcseg.crf.forest import is_forest_file
        if not is_forest_file(options.model):  # a structure prior is a forest (.npz)
            raise InputError(f"--model {options.model} and --labels structure exclude each "
                             "other unless the model is a structure prior (a forest from "
                             "pcseg train --structure-prior W); this is not a forest file")
    if options.max_walls < 1:
        raise InputError(f"--max-walls is {options.max_walls}; expected >= 1")


def intrinsics_from_options(options: Any, required: bool = True) -> Any:
    """The camera of ``intrinsics`` (JSON) or of all four of ``fx fy cx cy``.

    Parameters
    ----------
    options : object
        With ``intrinsics``, ``fx``, ``fy``, ``cx`` and ``cy`` attributes.
    required : bool
        Raise when neither is given.

    Returns
    -------
    intrinsics : pcseg.io.Intrinsics, (fx, fy, cx, cy) or None
        An ``Intrinsics`` read from the JSON file; the four numbers as a tuple (the image
        size is the caller's); None when neither is given and not ``required``.

    Raises
    ------
    InputError
        When both or only some of ``fx fy cx cy`` are given, or none and ``required``.
    """
    from pcseg.io import read_intrinsics
    names = ("fx", "fy", "cx", "cy")
    given = [n for n in names if getattr(options, n) is not None]
    if options.intrinsics and given:
        raise InputError("give either --intrinsics or --fx/--fy/--cx/--cy, not both")
    if options.intrinsics:
        return read_intrinsics(options.intrinsics)
    if not given and not required:
        return None
    if len(given) != 4:
        missing = ", ".join(f"--{n}" for n in names if n not in given)
        raise InputError("intrinsics are needed: give --intrinsics JSON or all of --fx --fy "
                         f"--cx --cy (missing: {missing})")
    return tuple(getattr(options, n) for n in names)
