"""``hmmr-bullet``: the command line. Makefile targets call it; nothing in the package imports it.

Bad input (scenario files, arguments, data) ends with one line on stderr and exit code 2.
"""

from __future__ import annotations

import logging
import sys
from typing import Sequence

from ..errors import HmmrError
from .parser import EXIT_BAD_INPUT, build_parser


def main(argv: Sequence[str] | None = None) -> int:
    """Run ``hmmr-bullet`` with ``argv`` (default: ``sys.argv[1:]``); returns the exit code."""
    parser = build_parser()
    args = parser.parse_args(argv)
    # hmmlearn logs tiny numerical likelihood decreases as warnings; the fit report already
    # states convergence honestly, so keep the terminal readable.
    logging.getLogger("hmmlearn").setLevel(logging.ERROR)
    try:
        return args.func(args)
    except HmmrError as e:
        print(f"hmmr-bullet: error: {e}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except KeyboardInterrupt:
        print("hmmr-bullet: interrupted", file=sys.stderr)
        return 130


__all__ = ["main", "build_parser", "EXIT_BAD_INPUT"]
