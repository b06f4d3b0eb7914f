"""An item process that fails on purpose, for the fault-isolation tests of ``pcseg batch``.

It is the real serve loop (:func:`pcseg.batch.serve`) with a request runner that first
makes the chosen items fail: exit, segv, oom, hang or raise. ``run_batch(...,
item_command=command({"item-id": "segv"}))`` runs a batch on it; the faults travel on the
command line, so they reach Ray workers too.
"""

import os
import signal
import sys
import time

MODES = ("exit", "segv", "oom", "hang", "raise")
#: Marks the faulty worker's arguments (its command line also holds "import serve; serve()",
#: which the tests look for to find live item processes).
CODE = "from tests.batch.faulty_worker import serve; serve()"


def command(faults):
    """The item command (after the interpreter) that fails ``faults`` (item id -> mode)."""
    for mode in faults.values():
        assert mode in MODES, mode
    return ["-c", CODE, *(f"{item}={mode}" for item, mode in faults.items())]


def inject(mode):
    """Fail on purpose."""
    if mode == "exit":
        os._exit(3)
    if mode == "segv":
        os.kill(os.getpid(), signal.SIGSEGV)
        time.sleep(10)
    if mode == "oom":
        import numpy as np
        hog = []
        for _ in range(64):  # at most 4 GiB, then wait to be killed
            hog.append(np.ones(2 ** 23))
            time.sleep(0.02)
        time.sleep(3600)
    if mode == "hang":
        time.sleep(3600)
    if mode == "raise":
        raise RuntimeError("injected fault")


def serve():
    """The item process's main loop, failing the items named on the command line."""
    from pcseg.batch import item_process

    faults = dict(arg.split("=", 1) for arg in sys.argv[1:])

    def run(request):
        if request["id"] in faults:
            inject(faults[request["id"]])
        return item_process.run_request(request)

    item_process.serve(run)
