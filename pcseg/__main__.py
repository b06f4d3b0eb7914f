"""``python -m pcseg``: the ``pcseg`` command."""

import sys

from pcseg.apps.main import main

sys.exit(main())
