"""``pcseg`` command: one subcommand per user job, each in its own module of ``apps``."""

import importlib
import sys

COMMANDS = {
    "label": ("pcseg.apps.label", "label one RGB-D frame: labeled PLY, pictures, summary"),
    "sequence": ("pcseg.apps.sequence", "label a whole RGB-D sequence with inter-frame cliques"),
    "train": ("pcseg.apps.train", "fit a class model (per-class Gaussians) from labeled frames"),
    "eval": ("pcseg.apps.eval", "score labelings against ground truth: CSV, markdown, chart"),
    "ablation": ("pcseg.apps.ablation", "reproduce Table I of the paper: seven CRF variants"),
    "synth": ("pcseg.apps.synth", "write a synthetic RGB-D sequence with exact ground truth"),
    "bench": ("pcseg.apps.bench", "per-stage timings and baselines measured in the same run"),
    "batch": ("pcseg.apps.batch", "label a manifest of frames and sequences: resumable, local or Ray"),
}

USAGE = "usage: pcseg COMMAND [options]   (pcseg COMMAND --help for each)\n\ncommands:\n" + \
    "\n".join(f"  {name:<10} {doc}" for name, (_, doc) in COMMANDS.items())


def main(argv=None):
    argv = sys.argv[1:] if argv is None else list(argv)
    if not argv or argv[0] in ("-h", "--help"):
        print(USAGE)
        return 0 if argv else 2
    name = argv[0]
    if name not in COMMANDS:
        print(f"pcseg: unknown command {name!r}; valid commands: {', '.join(COMMANDS)}",
              file=sys.stderr)
        return 2
    module = importlib.import_module(COMMANDS[name][0])
    return module.main(argv[1:])


if __name__ == "__main__":
    sys.exit(main())
