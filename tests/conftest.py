import os

os.environ.setdefault("MUJOCO_GL", "disable")


def pytest_configure(config):
  # Checks that pin the behaviour of shipped controller files (not of the
  # code): they run in CI like the rest; a new shipment updates them on
  # purpose. `-m shipped` runs only them, `-m "not shipped"` the rest.
  config.addinivalue_line(
      "markers", "shipped: pins the behaviour of a shipped controller file")
