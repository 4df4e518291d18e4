"""``python -m cablesort.cli``: the same as the ``cablesort`` command."""

import sys

from cablesort.cli import main

sys.exit(main())
