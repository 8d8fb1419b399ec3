"""`python -m protocols.replay RESULTS_DIR`: run recorded trials again, check them, film them.

The entry point; the code is protocols/watching/replay.py."""
import sys

from protocols.watching.replay import main

if __name__ == "__main__":
  sys.exit(main())
