"""``python -m granfrac``: the same command line as the ``granfrac`` script."""

from granfrac.cli import main

main()
