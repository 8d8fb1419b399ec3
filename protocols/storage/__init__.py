"""Storage upkeep of results directories: packing footfalls, retiring a reshipped controller's rows."""
