"""``python -m telemanip.cli``: the ``telemanip`` command."""

import sys

from telemanip.cli.entry import main

sys.exit(main())
