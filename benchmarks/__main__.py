"""``python -m granlog_benchmarks [--quick] [--only NAME] [-o DIR]``: as ``granlog bench``."""

import sys

from granlog.commands.bench import run_cli

sys.exit(run_cli(sys.argv[1:]))
