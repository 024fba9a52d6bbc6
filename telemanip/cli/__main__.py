"""``python -m telemanip.cli``: the ``telemanip`` command."""

import sys

from telemanip.cli.main import main

sys.exit(main())
