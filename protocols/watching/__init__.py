"""Watching trials: exact replay, film (filmstrip, MP4) and gait carpets."""
