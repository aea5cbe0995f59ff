"""``python -m octo_casadi.cli``: the ``octo-arm`` command."""

import sys

from . import main

sys.exit(main())
