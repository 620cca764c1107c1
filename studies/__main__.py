"""``python -m studies`` is the ``sphfdm`` command."""
import sys

from .cli import main

sys.exit(main())
