"""``python -m railvib.cli``: the ``railvib`` command."""
import sys

from railvib.cli import main

sys.exit(main())
