"""Pieces every pcseg application shares: logging set-up and the error exit."""

import argparse
import logging
import sys

from pcseg.errors import InputError

EXIT_OK, EXIT_FAILED, EXIT_BAD_INPUT = 0, 1, 2


class Formatter(argparse.ArgumentDefaultsHelpFormatter, argparse.RawDescriptionHelpFormatter):
    """Shows defaults and keeps the examples' line breaks."""


def parser(prog, description, examples):
    return argparse.ArgumentParser(prog=prog, description=description,
                                   epilog="examples:\n" + examples, formatter_class=Formatter)


def add_logging_args(p):
    p.add_argument("-v", "--verbose", action="count", default=0,
                   help="more log output (-vv for debug)")
    p.add_argument("-q", "--quiet", action="store_true", help="only warnings and errors")


def setup_logging(args):
    level = logging.WARNING if args.quiet else (logging.DEBUG if args.verbose > 1 else logging.INFO)
    logging.basicConfig(level=level, format="%(levelname)s %(name)s: %(message)s")


def run(prog, func, args):
    """Call ``func(args)``; bad input becomes one line on stderr and exit code 2."""
    try:
        return func(args) or EXIT_OK
    except InputError as exc:
        print(f"{prog}: error: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except KeyboardInterrupt:
        print(f"{prog}: interrupted", file=sys.stderr)
        return 130
