"""``python -m crossdex.cli SUB ...``: the ``crossdex`` command without the console script."""

import sys

from crossdex.cli import console

if __name__ == "__main__":
    sys.exit(console())
