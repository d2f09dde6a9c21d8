"""``python -m wcfmi.cli <verb> ...``: the ``wcfmi`` command without its console script."""

import sys

from wcfmi.cli import main

sys.exit(main())
