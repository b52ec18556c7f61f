"""``python -m railhunt.figures``.

After an interruption (exit code 128 + the signal) the process ends at once, its output
flushed, without Python's exit handlers: the worker processes are already killed, and
the handler of ``concurrent.futures`` that joins an executor's management thread can
wait for ever on an executor whose workers were killed (seen once in a CI run: the
command printed ``interrupted`` and was still running 120 s after SIGTERM)."""

import os
import signal
import sys

from railhunt.figures.command import main

code = main()
if code in (128 + signal.SIGINT, 128 + signal.SIGTERM):
    sys.stdout.flush()
    sys.stderr.flush()
    os._exit(code)
sys.exit(code)
