"""`python -m vfray …` mirrors the `vfray` command."""

import sys

from .cli import main

sys.exit(main())
