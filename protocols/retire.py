"""`python -m protocols.retire NAME [NAME ...] --out study/`: set a controller's results aside.

The entry point; the code is protocols/storage/retire.py."""
import sys

from protocols.storage.retire import main

if __name__ == "__main__":
  sys.exit(main())
