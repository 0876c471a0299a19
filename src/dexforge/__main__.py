"""``python -m dexforge``: the same command line as ``dexforge``."""

from dexforge.cli import main

main()
