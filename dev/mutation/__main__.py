"""``python -m dev.mutation``: the mutation-testing tool (see dev/mutation/__init__.py)."""
import sys

from . import main

sys.exit(main())
