"""Pieces every pcseg command shares: parsers, logging set-up and the error exit.

The options of ``pcseg label`` and ``pcseg sequence`` are declared once, in
:data:`pcseg.pipeline.options.OPTIONS`; :func:`command_parser` builds those two commands'
parsers from that table, and :func:`add_declared` adds declared options to the parsers of
the other commands (``train``, ``eval``, ``ablation``). The exit statuses are the library's
(:mod:`pcseg.errors`). The library is imported only where it is needed, so that a
command's ``--help`` stays quick.
"""

from __future__ import annotations

import argparse
import logging
import sys
from collections.abc import Callable, Sequence
from typing import TYPE_CHECKING, Any

from pcseg.errors import EXIT_BAD_INPUT, InputError

if TYPE_CHECKING:
    from pcseg.pipeline.options import Option

__all__ = ["Formatter", "parser", "command_parser", "add_declared", "job_options",
           "add_logging_args", "setup_logging", "run"]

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


def add_declared(p: argparse.ArgumentParser | argparse._ArgumentGroup, command: str,
                 names: Sequence[str] | None = None, group: str | None = None) -> None:
    """Declared options of ``command`` as arguments of ``p``.

    Parameters
    ----------
    p : argparse.ArgumentParser or argument group
        Where the arguments go (a section of the caller's ``--help``).
    command : {"label", "sequence"}
        Whose declaration (:func:`pcseg.pipeline.options.options_of`) is used.
    names : sequence of str, optional
        The options, by name, in this order.
    group : str, optional
        Without ``names``: every option of this ``--help`` section of ``command``
        (``"model"``), in declared order.
    """
    from pcseg.pipeline import options as table
    declared = table.options_of(command)
    chosen = ([declared[n] for n in names] if names is not None
              else [o for o in declared.values() if o.group == group])
    for option in chosen:
        _add_option(p, option)


def job_options(args: argparse.Namespace) -> dict[str, Any]:
    """The job's options of a parsed command line (without ``out`` and the logging ones)."""
    return {k: v for k, v in vars(args).items() if k not in ("out", "verbose", "quiet")}


def add_logging_args(p: argparse.ArgumentParser) -> None:
    """``-v`` / ``--verbose`` (repeatable) and ``-q`` / ``--quiet``."""
    p.add_argument("-v", "--verbose", action="count", default=0,
                   help="more log output (-vv for debug)")
    p.add_argument("-q", "--quiet", action="store_true", help="only warnings and errors")


def setup_logging(args: argparse.Namespace) -> None:
    """Log to stderr at the level of ``args.verbose`` / ``args.quiet`` (default INFO)."""
    level = logging.WARNING if args.quiet else (logging.DEBUG if args.verbose > 1 else logging.INFO)
    logging.basicConfig(level=level, format=LOG_FORMAT)


def run(prog: str, func: Callable[[Any], int], args: Any) -> int:
    """Call ``func(args)``; its exit status.

    Bad input (:class:`~pcseg.errors.InputError`) becomes one line on stderr and
    :data:`pcseg.errors.EXIT_BAD_INPUT`; an interrupt, 130 (128 + SIGINT).
    """
    try:
        return func(args)
    except InputError as exc:
        print(f"{prog}: error: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except KeyboardInterrupt:
        print(f"{prog}: interrupted", file=sys.stderr)
        return 130
