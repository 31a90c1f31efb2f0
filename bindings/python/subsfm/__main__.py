"""python -m subsfm: the command-line tool (subsfm.cli)."""
import sys

from .cli import main

sys.exit(main())
