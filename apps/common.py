"""Pieces every pcseg command shares: parsers, logging set-up and the error exit.

The options of ``pcseg label`` and ``pcseg sequence`` are declared once, in
:data:`pcseg.pipeline.options.OPTIONS`; :func:`command_parser` builds those two commands'
parsers from that table (and :func:`add_model_args` the model options of the others). The
library is imported only where it is needed, so that a command's ``--help`` stays quick.
"""

from __future__ import annotations

import argparse
import logging
import sys
from collections.abc import Callable
from typing import TYPE_CHECKING, Any

from pcseg.errors import InputError

if TYPE_CHECKING:
    from pcseg.pipeline.options import Option

__all__ = ["EXIT_OK", "EXIT_FAILED", "EXIT_BAD_INPUT", "Formatter", "parser",
           "command_parser", "job_options", "add_logging_args", "setup_logging", "run",
           "add_model_args", "config_from_args", "check_labels_args", "intrinsics_from_args",
           "load_model_arg"]

# The exit statuses of pcseg.pipeline.jobs (done, a picture missing, bad input), here
# without importing the library: the commands that need none of it start faster.
EXIT_OK, EXIT_FAILED, EXIT_BAD_INPUT = 0, 1, 2
LOG_FORMAT = "%(levelname)s %(name)s: %(message)s"


class Formatter(argparse.ArgumentDefaultsHelpFormatter, argparse.RawDescriptionHelpFormatter):
    """Shows defaults and keeps the examples' line breaks."""


def parser(prog: str, description: str, examples: str) -> argparse.ArgumentParser:
    """An argument parser with pcseg's help layout: defaults shown, examples at the end."""
    return argparse.ArgumentParser(prog=prog, description=description,
                                   epilog="examples:\n" + examples, formatter_class=Formatter)


def _add_option(p: argparse.ArgumentParser | argparse._ArgumentGroup,
                option: Option) -> None:
    """One declared option as an argparse argument."""
    help_text = option.help_text()
    if option.positional:
        p.add_argument(option.name, help=help_text)
    elif option.type is bool:
        p.add_argument(option.flag, action="store_true", help=help_text)
    else:
        kwargs: dict[str, Any] = {"default": option.default, "help": help_text}
        if option.type is not str:
            kwargs["type"] = option.type
        if option.required:
            kwargs["required"] = True
        if option.metavar:
            kwargs["metavar"] = option.metavar
        p.add_argument(option.flag, **kwargs)


def _add_options(p: argparse.ArgumentParser, options: list[Option]) -> None:
    """``options`` in order, each in its --help section (created on first use)."""
    groups: dict[str | None, Any] = {None: p}
    for option in options:
        if option.group not in groups:
            groups[option.group] = p.add_argument_group(option.group)
        _add_option(groups[option.group], option)


def command_parser(command: str, description: str, examples: str) -> argparse.ArgumentParser:
    """The parser of ``pcseg label`` or ``pcseg sequence``, from the declared options.

    Parameters
    ----------
    command : {"label", "sequence"}
    description, examples : str
        The --help text before and after the options.

    Returns
    -------
    argparse.ArgumentParser
        Its namespace holds one attribute per option (the option's name), plus
        ``verbose`` and ``quiet``.
    """
    from pcseg.pipeline import options as table
    p = parser(f"pcseg {command}", description, examples)
    _add_options(p, list(table.options_of(command).values()))
    add_logging_args(p)
    return p


def job_options(args: argparse.Namespace) -> dict[str, Any]:
    """The job's options of a parsed command line (without ``out`` and the logging ones)."""
    return {k: v for k, v in vars(args).items() if k not in ("out", "verbose", "quiet")}


def add_logging_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("-v", "--verbose", action="count", default=0,
                   help="more log output (-vv for debug)")
    p.add_argument("-q", "--quiet", action="store_true", help="only warnings and errors")


def setup_logging(args: argparse.Namespace) -> None:
    level = logging.WARNING if args.quiet else (logging.DEBUG if args.verbose > 1 else logging.INFO)
    logging.basicConfig(level=level, format=LOG_FORMAT)


def run(prog: str, func: Callable[[Any], int | None], args: Any) -> int:
    """Call ``func(args)``; bad input becomes one line on stderr and exit code 2."""
    try:
        return func(args) or EXIT_OK
    except InputError as exc:
        print(f"{prog}: error: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except KeyboardInterrupt:
        print(f"{prog}: interrupted", file=sys.stderr)
        return 130


def add_model_args(p: argparse.ArgumentParser) -> argparse._ArgumentGroup:
    """The labeling options shared by the commands (defaults: the paper's), as the "model"
    section of ``p``."""
    from pcseg.pipeline import options as table
    m = p.add_argument_group("model")
    for option in table.options_of("label").values():
        if option.group == "model":
            _add_option(m, option)
    return m


def config_from_args(args: argparse.Namespace):
    """LabelConfig from the options of :func:`add_model_args`."""
    from pcseg.pipeline.options import label_config
    return label_config(args)


def check_labels_args(args: argparse.Namespace) -> None:
    """--labels is a known mode and does not clash with --model."""
    from pcseg.pipeline.options import check_labels_options
    check_labels_options(args)


def intrinsics_from_args(args: argparse.Namespace, required: bool = True):
    """--intrinsics JSON as Intrinsics, or all four of --fx --fy --cx --cy as a tuple
    (the image size is the caller's), or None when neither is given and not required."""
    from pcseg.pipeline.options import intrinsics_from_options
    return intrinsics_from_options(args, required)


def load_model_arg(args: argparse.Namespace):
    """The --model file, or None."""
    from pcseg.crf import models
    return models.load_model(args.model) if args.model else None
