"""`python -m protocols.adjustment RESULTS_DIR [--base framework_blind] [--out DIR]`:

The entry point; the code is protocols/analysis/adjustment.py."""
import sys

from protocols.analysis.adjustment import main

if __name__ == "__main__":
  sys.exit(main())
