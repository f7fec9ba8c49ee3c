import sys

from granlog.commands.bench import run_cli

sys.exit(run_cli())
