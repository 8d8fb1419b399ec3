"""`python -m protocols.pack DIR` / `--unpack DIR`: both tables as one file per controller.

The entry point; the code is protocols/storage/pack.py."""
import sys

from protocols.storage.pack import main

if __name__ == "__main__":
  sys.exit(main())
