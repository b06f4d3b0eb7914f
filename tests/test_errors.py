"""InputError and the commands' exit statuses: one definition (pcseg.errors), cheap to import."""

import subprocess
import sys

import pytest

from pcseg import errors
from pcseg.pipeline import jobs


def test_one_definition_re_exported_by_the_jobs():
    assert (errors.EXIT_OK, errors.EXIT_FAILED, errors.EXIT_BAD_INPUT) == (0, 1, 2)
    assert (jobs.EXIT_OK, jobs.EXIT_FAILED, jobs.EXIT_BAD_INPUT) == (0, 1, 2)
    assert jobs.EXIT_BAD_INPUT is errors.EXIT_BAD_INPUT


def test_importing_it_loads_no_pipeline():
    code = ("import sys, pcseg.errors, pcseg.apps.common; "
            "assert 'numpy' not in sys.modules and 'pcseg.pipeline' not in sys.modules")
    subprocess.run([sys.executable, "-c", code], check=True)


def test_check_choice_lists_the_valid_choices():
    assert errors.check_choice("solver", "icm", ("icm", "expansion")) == "icm"
    message = "unknown solver 'x'; valid choices: icm, expansion"
    with pytest.raises(errors.InputError, match=message):
        errors.check_choice("solver", "x", ("icm", "expansion"))


def test_interrupted_carries_the_signal_and_its_exit_status():
    import signal
    exc = errors.Interrupted(signal.SIGTERM)
    assert isinstance(exc, BaseException) and not isinstance(exc, Exception)
    assert exc.signal_number == 15 and exc.exit_status == 143 == errors.EXIT_SIGTERM
    assert str(exc) == "stopped by SIGTERM"
    assert errors.Interrupted(2, "interrupted at frame 3").exit_status == 130 == errors.EXIT_SIGINT
    with pytest.raises(errors.Interrupted, match="SIGTERM"):
        errors.raise_interrupted(signal.SIGTERM, None)


def test_a_signal_inside_an_extensions_import_is_still_an_interruption():
    import signal

    from pcseg.apps.common import interruption
    try:
        try:
            errors.raise_interrupted(signal.SIGTERM)
        except errors.Interrupted as exc:
            raise ImportError("initialization failed") from exc
    except ImportError as exc:
        assert isinstance(interruption(exc), errors.Interrupted)
    assert errors.received_signal() == signal.SIGTERM
    # the chain dropped (as some C extensions do): the remembered signal still tells
    assert interruption(ImportError("initialization failed")).exit_status == 143
    assert interruption(ValueError("x")) is None
    errors._received.clear()
