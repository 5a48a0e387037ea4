"""``python -m lfdkit`` runs the command line."""

import sys

from lfdkit.cli import main

sys.exit(main())
