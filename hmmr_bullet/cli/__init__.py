"""``hmmr-bullet``: the command line. Makefile targets call it; nothing in the package imports it.

A command reads its flags into the request of an experiment, calls it, hands the result to
:mod:`hmmr_bullet.output` and prints. Bad input (scenario files, arguments, data) ends with
one line on stderr and exit code 2.
"""

from __future__ import annotations

import atexit
import contextlib
import importlib
import logging
import os
import signal
import sys
import threading
import warnings
from typing import Callable, Sequence

from ..errors import FitWarning, HmmrError
from ..output.lock import OutputLocks
from ..processes import INTERRUPT_SIGNALS
from .parser import EXIT_BAD_INPUT, build_parser


_deferred = False  # an interruption came during an import and waits for its end


def _interrupt(signum, frame):
    """SIGTERM and Ctrl-C: unwind (stop worker processes, remove temporary files), exit 130.

    Not while a module is being imported: a KeyboardInterrupt raised while a library
    initialises comes out as that library's ImportError (a traceback and exit 1) or leaves it
    half set up. The interruption is then taken once the import is done (checked every 20 ms),
    or at a second SIGTERM or Ctrl-C."""
    global _deferred
    if not _deferred or signum == signal.SIGALRM:
        while frame is not None:
            if frame.f_code.co_filename.startswith("<frozen importlib"):
                _deferred = True
                signal.setitimer(signal.ITIMER_REAL, 0.02)
                return
            frame = frame.f_back
    _deferred = False
    raise KeyboardInterrupt


@contextlib.contextmanager
def _interruptible():
    """:func:`_interrupt` handles :data:`~hmmr_bullet.processes.INTERRUPT_SIGNALS` (SIGTERM, Ctrl-C,
    and SIGALRM for one that came during an import) while the block runs; the previous
    handlers are back after it (``main`` also runs in notebooks and tests). Signals reach the
    main thread only: elsewhere nothing changes."""
    global _deferred
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    old = {s: signal.signal(s, _interrupt) for s in INTERRUPT_SIGNALS}
    try:
        yield
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        _deferred = False
        for s, handler in old.items():
            signal.signal(s, handler)


@contextlib.contextmanager
def _notes():
    """Our warnings (:class:`~hmmr_bullet.errors.FitWarning`) print as ``note:`` lines, as the
    command's other notes do, each once; others go where they went (the log, shown with -v)."""
    with warnings.catch_warnings():
        elsewhere, said = warnings.showwarning, set()

        def show(message, category, filename, lineno, file=None, line=None):
            if not issubclass(category, FitWarning):
                elsewhere(message, category, filename, lineno, file, line)
            elif str(message) not in said:  # once: a warning's own registry forgets what it showed
                said.add(str(message))  # whenever a filter changes, as each EM run's does
                print(f"note: {message}")

        warnings.showwarning = show
        # last: a filter the user set (-W, PYTHONWARNINGS) still decides
        warnings.simplefilter("always", FitWarning, append=True)
        yield


def command(args) -> Callable[..., int]:
    """The function that runs ``args.command``, ``cmd_<command>`` of its module (the parser's
    ``module``): imported here, so that a command loads only what it needs."""
    module = importlib.import_module(f"{__name__}.{args.module}")
    return getattr(module, f"cmd_{args.command}")


def _printable(text: str) -> str:
    """``text`` with its control characters (a newline or an ESC in a file name) written as
    escapes: the error stays one line, and the terminal shows a name instead of obeying it."""
    return "".join(c if c.isprintable() else c.encode("unicode_escape").decode("ascii") for c in text)


def main(argv: Sequence[str] | None = None) -> int:
    """Run ``hmmr-bullet`` with ``argv`` (default: ``sys.argv[1:]``); returns the exit code."""
    parser = build_parser()
    args = parser.parse_args(argv)
    # The terminal shows our messages, not libraries' chatter: hmmlearn logs tiny numerical
    # likelihood decreases (the fit report states convergence honestly) and numpy/sklearn
    # warnings would print before our one error line. With -v they are shown, as log lines.
    verbose = getattr(args, "verbose", False)
    logging.captureWarnings(True)
    logging.basicConfig(format="%(name)s: %(message)s", level=logging.INFO if verbose else logging.ERROR)
    for name in ("hmmlearn", "py.warnings"):
        logging.getLogger(name).setLevel(logging.INFO if verbose else logging.ERROR)
    try:
        with _interruptible(), _notes(), OutputLocks() as args.output_locks:  # the folders the command writes into
            return command(args)(args)
    except HmmrError as e:
        print(f"hmmr-bullet: error: {_printable(str(e))}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except KeyboardInterrupt:
        # CPython notes a KeyboardInterrupt that leaves code run by exec() on a string (numba
        # and dataclasses build functions that way, so a Ctrl-C or SIGTERM can land there) and,
        # under `python -m`, ends the process by SIGINT at exit instead of with our code. A
        # string exec that ends normally clears that note.
        exec("")  # noqa: S102
        print("hmmr-bullet: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:  # `hmmr-bullet list | head`: the reader left; not an error of ours
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 0
    except OSError as e:  # a path the checks did not foresee (a name too long): the path and why, one line
        if e.filename is None:
            raise
        print(f"hmmr-bullet: error: {_printable(f'{e.filename}: {e.strerror or type(e).__name__}')}", file=sys.stderr)
        return EXIT_BAD_INPUT


def run() -> int:
    """The ``hmmr-bullet`` console script (and ``python -m hmmr_bullet``): :func:`main`; after a
    successful command, exit without tearing the interpreter's modules down.

    By then every result is written (atomically) and closed, every worker pool has been shut
    down by its ``with`` block, and freeing numba's, scikit-learn's and matplotlib's module
    state would only add to the run's time (measured in the README). The exit handlers run and
    the output streams are flushed first, so nothing is lost. An error or an interruption
    exits the usual way (its exit code returned): workers may have been killed there, and the
    full teardown leaves multiprocessing's resource tracker nothing to warn about.
    """
    code = main()
    if code != 0:
        return code
    # the exit handlers still run: multiprocessing's finalizers, logging's shutdown,
    # temporary files
    atexit._run_exitfuncs()
    for stream in (sys.stdout, sys.stderr):
        try:
            if stream is not None:  # None: started with the stream closed (hmmr-bullet list >&-)
                stream.flush()
        except (BrokenPipeError, ValueError):  # a reader that left, or a stream closed by a test
            pass
    os._exit(0)


__all__ = ["main", "run", "build_parser", "EXIT_BAD_INPUT"]
