"""``python -m octo_casadi.codegen JOB``: the detached background build (see
:mod:`octo_casadi.codegen.background`)."""

import sys

from .background import main

if __name__ == "__main__":
    sys.exit(main(sys.argv[1]))
