"""``python -m shaketest``: the same command line as the ``shaketest`` console script.

For a tree used without its console script installed (a checkout on ``PYTHONPATH``, an
interpreter without the venv's ``bin/`` on the path).
"""

from .cli.entry import main

main()
