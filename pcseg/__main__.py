"""``python -m pcseg``: the ``pcseg`` command."""

import sys

try:
    from pcseg.apps.main import main
except KeyboardInterrupt:  # Ctrl-C while the command is still being imported: quiet
    sys.stderr.write("pcseg: interrupted\n")
    sys.exit(130)

sys.exit(main())
