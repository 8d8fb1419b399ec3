"""`python -m protocols.figure results/`: the study's 4 x 4 figure, from trials.csv alone.

The entry point; the code is protocols/analysis/figure.py."""
import sys

from protocols.analysis.figure import main

if __name__ == "__main__":
  sys.exit(main())
