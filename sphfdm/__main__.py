"""``python -m sphfdm`` is the ``sphfdm`` command."""
import sys

from .studies.cli import main

sys.exit(main())
