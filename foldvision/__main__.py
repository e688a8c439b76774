"""`python -m foldvision` runs the same command line as the `foldvision` script."""

import sys

from .cli import main

sys.exit(main())
