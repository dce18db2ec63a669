"""``python -m torchrl_goexplore.cli``: the ``goexplore`` command."""

import sys

from torchrl_goexplore.cli.commands import main

sys.exit(main())
