"""`python -m protocols.carpet RESULTS_DIR`: gait carpets, touchdowns around the near edge.

The entry point; the code is protocols/watching/carpet.py."""
import sys

from protocols.watching.carpet import main

if __name__ == "__main__":
  sys.exit(main())
