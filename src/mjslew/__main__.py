"""``python -m mjslew``: the same as the ``mjslew`` command."""
import sys

from mjslew.cli import main

sys.exit(main())
