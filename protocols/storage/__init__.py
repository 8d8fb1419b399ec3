"""Storage upkeep of results directories: packing footfalls, retiring a
reshipped controller's rows, and reading rows back from git history."""
