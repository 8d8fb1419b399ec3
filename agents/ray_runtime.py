"""Ray, where training collection or protocol trials run on it.

Ray is an optional dependency (`pip install -e ".[ray]"`); only the `ray`
executors import it, through `import_ray`, so the base install never needs
it. `connect` joins a cluster (`address`: 'auto' or HOST:PORT) or, with no
address, starts a local instance sized to this machine; a Ray already
initialised in this process (a test's, a notebook's) is used as it is.
"""

import os
from typing import Optional

INSTALL_HINT = 'pip install -e ".[ray]"'
EXECUTORS = ('local', 'ray')

# What a worker that runs JAX and MuJoCo on one CPU should see before either
# is imported: one thread each, since N workers already fill N cores.
SINGLE_THREAD_ENV = {
    'OMP_NUM_THREADS': '1',
    'OPENBLAS_NUM_THREADS': '1',
    'MKL_NUM_THREADS': '1',
    'XLA_FLAGS': '--xla_cpu_multi_thread_eigen=false intra_op_parallelism_threads=1',
    'MUJOCO_GL': 'disable',
}


def import_ray():
  """The ray module, or an ImportError that says how to install it."""
  try:
    import ray  # pylint: disable=import-outside-toplevel
  except ImportError as error:
    raise ImportError(f'the ray executor needs Ray: {INSTALL_HINT} ({error})') from None
  return ray


def single_thread_environment():
  """Applies SINGLE_THREAD_ENV to this process (call before JAX starts its
  backend). A variable already set is kept, but XLA_FLAGS is a list: the
  one-thread flags it lacks are added to what it holds (the tests' own level
  flag, a user's dump flags), so that a set XLA_FLAGS never turns them off."""
  for name, value in SINGLE_THREAD_ENV.items():
    if name == 'XLA_FLAGS' and os.environ.get(name):
      held = os.environ[name].split()
      names = {flag.split('=')[0] for flag in held}
      missing = [flag for flag in value.split() if flag.split('=')[0] not in names]
      os.environ[name] = ' '.join(held + missing)
    else:
      os.environ.setdefault(name, value)


def enter_driver_directory(path: str) -> None:
  """Makes a worker's working directory the driver's, where relative
  controller and base paths resolve (every node holds the repository at the
  same path: docs/cluster.md)."""
  try:
    os.chdir(path)
  except OSError as error:
    raise RuntimeError(f'this Ray node has no {path} ({error}): every node needs the '
                       'repository at the path the driver runs in (docs/cluster.md)') from None


def connect(address: Optional[str] = None, num_cpus: Optional[int] = None):
  """Joins (or starts) Ray; returns the ray module.

  Args:
    address: None starts a local instance with `num_cpus` CPUs (default:
      this machine's); 'auto' or HOST:PORT joins a running cluster.
    num_cpus: a local instance's size; must be None with an address (a
      cluster's size is its nodes').
  """
  ray = import_ray()
  if ray.is_initialized():
    return ray
  if address is not None and num_cpus is not None:
    raise ValueError('num_cpus sizes a local Ray instance; a cluster at an '
                     'address has its own')
  options = dict(include_dashboard=False, log_to_driver=True)
  if address is None:
    options['num_cpus'] = num_cpus or os.cpu_count() or 1
  else:
    options['address'] = address
  ray.init(**options)
  return ray


def cluster_cpus() -> int:
  """CPUs of the Ray this process is connected to."""
  ray = import_ray()
  return max(1, int(ray.cluster_resources().get('CPU', 1)))
