"""`python -m protocols.analyze RESULTS_DIR [--out DIR]`: affordance functions and thresholds.

The entry point; the code is protocols/analysis/analyze.py."""
import sys

from protocols.analysis.analyze import main

if __name__ == "__main__":
  sys.exit(main())
