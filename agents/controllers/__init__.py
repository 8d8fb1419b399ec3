"""What protocols and users run: the Controller's parts (networks, skills, residual on a named base,
imported networks), controller.json composition, the checkpoint format and the observation layout.

Light on purpose, like agents/: nothing is imported here."""
