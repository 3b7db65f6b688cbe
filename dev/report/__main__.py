"""``python -m dev.report``: the documentation's figures generator (see dev/report/__init__.py)."""
import sys

from . import main

sys.exit(main())
