"""Command line: ``telemanip serve`` (the browser app), ``run`` (one headless experiment), ``compare`` (the
paper's comparison), ``sweep``, ``bench``, ``task``, ``replay``, ``gains``, and the API's programs ``master``
and ``camera``; one module a command (``telemanip/cli/run.py`` is ``telemanip run``), the options they share
in :mod:`~telemanip.cli.arguments`, where their output goes in :mod:`~telemanip.cli.output`.

Bad input gives one line on stderr that names the value, exit status 2, and no output file.
"""

from telemanip.cli.entry import build_parser, main

__all__ = ["build_parser", "main"]
