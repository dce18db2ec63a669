"""``python -m torchrl_goexplore.cli``: the ``goexplore`` command."""

import sys

from torchrl_goexplore.cli.commands import main

if __name__ == "__main__":
    sys.exit(main())
