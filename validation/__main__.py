"""``python -m granlog_validation [--quick] [-o DIR]``: run the validation suite."""

import sys

from .runner import main

sys.exit(main(sys.argv[1:]))
