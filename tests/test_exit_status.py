"""The commands' exit statuses: one definition (pcseg.exit_status), cheap to import."""

import subprocess
import sys

from pcseg import exit_status
from pcseg.pipeline import jobs


def test_one_definition_re_exported_by_the_jobs():
    assert (exit_status.EXIT_OK, exit_status.EXIT_FAILED, exit_status.EXIT_BAD_INPUT) == (0, 1, 2)
    assert (jobs.EXIT_OK, jobs.EXIT_FAILED, jobs.EXIT_BAD_INPUT) == (0, 1, 2)
    assert jobs.EXIT_BAD_INPUT is exit_status.EXIT_BAD_INPUT


def test_importing_it_loads_no_pipeline():
    code = ("import sys, pcseg.exit_status, pcseg.apps.common; "
            "assert 'numpy' not in sys.modules and 'pcseg.pipeline' not in sys.modules")
    subprocess.run([sys.executable, "-c", code], check=True)
