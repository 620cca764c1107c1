"""``python -m sphfdm`` is the ``sphfdm`` command."""
import sys

from sphfdm.studies.cli import main

sys.exit(main())
