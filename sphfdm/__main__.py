"""``python -m sphfdm`` is the ``sphfdm`` command (``launcher``: interrupts end it quietly)."""
import sys

from .launcher import main

sys.exit(main())
