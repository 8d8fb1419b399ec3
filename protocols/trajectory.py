"""`python -m protocols.trajectory RUN_OR_CONTROLLER_DIR`: thresholds over training.

The entry point; the code is protocols/analysis/trajectory.py."""
import sys

from protocols.analysis.trajectory import main

if __name__ == "__main__":
  sys.exit(main())
