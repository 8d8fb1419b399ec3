"""Work spread over workers: local processes or Ray actors, one interface.

The one executor of the project: training's environment blocks and rollout
workers and protocols' trial workers all run on it. A worker is an object
that `make(*args)` builds in its own process (a process forked from a fork server, or a Ray
actor on this machine or a cluster); the driver calls its methods, in one
of two ways:
  - `call_all(method, payloads)`, in lockstep: payload i goes to worker i,
    all before any answer is read, so the workers run at once; the answers
    come back in worker order (training, which steps every block together);
  - `stream(method, groups)`, as workers come free: each group, a list of
    payloads, goes to one worker, which answers its calls in order, and every
    answer is yielded as it comes (protocol trials: a group is one
    controller at one level, so the worker's scene serves all of it). On
    Ray, a worker that dies takes only its unanswered calls: they go back to
    the queue as a group for a fresh worker, at most MAX_ATTEMPTS times.
A payload is the tuple of the method's arguments. Errors: an exception of a
type in `refuse` (bad input, such as an unbuildable controller) comes back
as a ValueError with its message alone; any other as a RuntimeError that
names the worker and carries its traceback; a dead local worker as a
RuntimeError with its exit code. Every worker runs one thread of BLAS and
XLA (N workers already fill N cores) and dies with the driver.
"""
import collections
import contextlib
import multiprocessing
import multiprocessing.connection
import os
import sys
import traceback
from typing import Callable, Optional, Sequence

from agents import ray_runtime

# A group whose worker died this many times is not tried again: a call that
# kills every worker it meets would otherwise loop for ever.
MAX_ATTEMPTS = 3


def default_num_workers() -> int:
  """One worker per core this process may use."""
  try:
    return len(os.sched_getaffinity(0))
  except AttributeError:  # not Linux
    return os.cpu_count() or 1


# What a fork server imports once, so that each worker forked from it starts
# in ~0.03 s instead of importing them again (2.4-3.4 s a worker, spawned).
# None of them starts JAX's backend at import (tests/test_executor.py), and
# no fork happens in a process that has one.
PRELOAD = ('numpy', 'jax', 'mujoco', 'dm_control.composer', 'cassie_suite',
           'agents.ppo.agent')


# Settings that modules read when they are imported (thread counts, JAX's
# and XLA's options, MuJoCo's GL, the import path). A fork server keeps those
# it started with, so a driver that has changed any since gets spawned
# workers, which import under the new ones.
_IMPORT_SETTINGS = ('JAX_', 'XLA_', 'MUJOCO_', 'OMP_', 'MKL_', 'OPENBLAS_', 'PYTHON')
_server_started_with = []  # [the settings the fork server started with]


def _import_state():
  settings = sorted((k, v) for k, v in os.environ.items() if k.startswith(_IMPORT_SETTINGS))
  return tuple(settings), tuple(sys.path)


def _context(make):
  """Forked from a fork server that has imported PRELOAD and the first
  worker's module, where the platform has one and the import settings are
  still the server's; else spawned."""
  if 'forkserver' not in multiprocessing.get_all_start_methods():
    return multiprocessing.get_context('spawn')
  if not _server_started_with:
    _server_started_with.append(_import_state())
    multiprocessing.get_context('forkserver').set_forkserver_preload(
        list(PRELOAD) + [make.__module__])  # read when the first worker starts it
  elif _server_started_with[0] != _import_state():
    return multiprocessing.get_context('spawn')
  return multiprocessing.get_context('forkserver')


def _alive(pid):
  try:
    os.kill(pid, 0)
    return True
  except ProcessLookupError:
    return False
  except PermissionError:
    return True


def _die_with_parent(driver):
  """Asks Linux to kill this worker if its parent dies (even by kill -9): the
  driver, or the fork server, which ends with the driver."""
  try:
    import ctypes  # pylint: disable=import-outside-toplevel
    import signal  # pylint: disable=import-outside-toplevel
    ctypes.CDLL('libc.so.6', use_errno=True).prctl(1, signal.SIGKILL)  # PR_SET_PDEATHSIG
  except (OSError, AttributeError):
    pass  # not Linux: the driver check between calls still stops the worker
  if not _alive(driver):
    os._exit(1)


@contextlib.contextmanager
def _single_thread_children():
  """The one-thread settings in the environment a spawned child starts with:
  it imports numpy and MuJoCo while unpickling its worker, before any of its
  own code runs. The driver's own environment is put back afterwards."""
  saved = {name: os.environ.get(name) for name in ray_runtime.SINGLE_THREAD_ENV}
  ray_runtime.single_thread_environment()
  try:
    yield
  finally:
    for name, value in saved.items():
      if value is None:
        os.environ.pop(name, None)
      else:
        os.environ[name] = value


def _answer(function, refuse):
  try:
    return ('ok', function())
  except refuse as error:
    return ('refused', str(error))
  except Exception:  # pylint: disable=broad-except
    return ('error', traceback.format_exc())


def _serve(connection, make, args, driver, refuse, environment):
  """A worker process: builds its worker, then answers the driver's calls.
  It takes the driver's environment as it is now: a fork server keeps the
  one it started with."""
  os.environ.clear()
  os.environ.update(environment)
  ray_runtime.single_thread_environment()
  _die_with_parent(driver)
  try:
    status, worker = _answer(lambda: make(*args), refuse)
    connection.send((status, None if status == 'ok' else worker))
    while status == 'ok':
      message = connection.recv()
      if message[0] == 'close':
        close = getattr(worker, 'close', None)
        connection.send(_answer(close if callable(close) else (lambda: None), refuse))
        return
      if not _alive(driver):
        os._exit(1)
      _, method, payload = message
      connection.send(_answer(lambda: getattr(worker, method)(*payload), refuse))
  except (KeyboardInterrupt, EOFError, BrokenPipeError):
    return


class Processes:
  """Workers as processes on this machine, one pipe each.

  Forked from a fork server (`_context`), never from the driver: a process
  that has run JAX must not be forked, and the server has not.
  """

  def __init__(self, make: Callable, args_per_worker: Sequence[tuple], name: str,
               refuse: tuple = ()):
    self.name = name
    self._refuse = tuple(refuse)  # () catches nothing: every error is a RuntimeError
    self._connections, self._processes = [], []
    with _single_thread_children():  # the fork server, started by the first, has them too
      context = _context(make)
      for args in args_per_worker:
        parent, child = context.Pipe()
        process = context.Process(target=_serve, daemon=True,
                                  args=(child, make, tuple(args), os.getpid(), self._refuse,
                                        dict(os.environ)))
        process.start()
        child.close()
        self._connections.append(parent)
        self._processes.append(process)
    for index in range(len(self._connections)):
      self._receive(index)  # each worker is built, or its error raised

  def __len__(self):
    return len(self._connections)

  def _receive(self, index):
    try:
      status, payload = self._connections[index].recv()
    except (EOFError, OSError) as error:
      self._processes[index].join(timeout=5)  # reaped, so that its exit code is known
      code = self._processes[index].exitcode
      self.close()
      raise RuntimeError(f'{self.name} {index} died (exit code {code})') from error
    if status == 'ok':
      return payload
    self.close()
    if status == 'refused':
      raise ValueError(payload)
    raise RuntimeError(f'{self.name} {index} failed:\n{payload}')

  def call_all(self, method: str, payloads: Sequence[tuple], shared: tuple = ()) -> list:
    """method(*shared, *payloads[i]) on worker i, all at once; the answers
    in order. (`shared` goes to every worker: on Ray it is sent once.)"""
    if len(payloads) != len(self._connections):
      raise ValueError(f'{len(payloads)} payloads for {len(self._connections)} workers')
    for connection, payload in zip(self._connections, payloads):
      connection.send(('call', method, tuple(shared) + tuple(payload)))
    return [self._receive(index) for index in range(len(self._connections))]

  def stream(self, method: str, groups: Sequence[Sequence[tuple]], describe=None):
    """Yields method(*payload)'s answers as they come; each group on one
    worker, in order. Left midway, the stream leaves calls in flight: close
    the workers then. (`describe` is for Ray's messages; unused here.)"""
    del describe
    queue = collections.deque(list(group) for group in groups if group)
    current = {}  # worker index -> the rest of its group
    index_of = {connection: i for i, connection in enumerate(self._connections)}

    def next_call(index):
      if not current.get(index) and queue:
        current[index] = queue.popleft()
      if current.get(index):
        self._connections[index].send(('call', method, tuple(current[index].pop(0))))
        return True
      current.pop(index, None)
      return False

    busy = {i for i in range(len(self._connections)) if next_call(i)}
    while busy:
      ready = multiprocessing.connection.wait([self._connections[i] for i in busy], timeout=1.0)
      for connection in ready:
        index = index_of[connection]
        yield self._receive(index)
        if not next_call(index):
          busy.discard(index)
      if not ready:
        dead = [(i, self._processes[i].exitcode) for i in busy
                if self._processes[i].exitcode not in (None, 0)]
        if dead:
          self.close()
          raise RuntimeError(f'{self.name} {dead[0][0]} died (exit code {dead[0][1]})')

  def close(self) -> None:
    for connection in self._connections:
      try:
        connection.send(('close',))
      except (BrokenPipeError, OSError):
        pass
    for connection, process in zip(self._connections, self._processes):
      try:
        if connection.poll(5):
          connection.recv()
      except (EOFError, OSError):
        pass
      process.join(timeout=5)
      if process.is_alive():
        process.terminate()
        process.join(timeout=5)
      connection.close()
    self._connections, self._processes = [], []

  def __enter__(self):
    return self

  def __exit__(self, *unused):
    self.close()


class _RayWorker:
  """A Ray actor around one worker, in the driver's working directory."""

  def __init__(self, make, args, directory):
    ray_runtime.single_thread_environment()
    ray_runtime.enter_driver_directory(directory)
    self._worker = make(*args)

  def call(self, method, payload, shared=()):
    return getattr(self._worker, method)(*shared, *payload)


class RayActors:
  """Workers as Ray actors (one CPU each), on a local Ray or a cluster.

  `address` None starts a local Ray of `num_cpus` CPUs (default: this
  machine's); 'auto' or HOST:PORT joins a cluster.
  """

  def __init__(self, make: Callable, args_per_worker: Sequence[tuple], name: str,
               address: Optional[str] = None, num_cpus: Optional[int] = None):
    self.name = name
    self._ray = ray_runtime.connect(address, num_cpus=num_cpus if address is None else None)
    self._class = self._ray.remote(num_cpus=1, max_restarts=0)(_RayWorker)
    self._directory = os.getcwd()
    self._make = make
    self._args = [tuple(args) for args in args_per_worker]
    self._actors = [self._new(args) for args in self._args]

  def _new(self, args):
    return self._class.remote(self._make, args, self._directory)

  def __len__(self):
    return len(self._actors)

  def call_all(self, method: str, payloads: Sequence[tuple], shared: tuple = ()) -> list:
    if len(payloads) != len(self._actors):
      raise ValueError(f'{len(payloads)} payloads for {len(self._actors)} workers')
    common = self._ray.put(tuple(shared))  # into the object store once, for every actor
    refs = [actor.call.remote(method, tuple(payload), common)
            for actor, payload in zip(self._actors, payloads)]
    try:
      return self._ray.get(refs)
    except self._ray.exceptions.RayError as error:
      raise RuntimeError(f'a {self.name} failed: {error}') from None

  def stream(self, method: str, groups: Sequence[Sequence[tuple]], describe=None):
    """As Processes.stream; a dead actor's unanswered calls go to a fresh one.

    describe(group): words for a group lost MAX_ATTEMPTS times.
    """
    ray = self._ray
    queue = collections.deque((list(group), 1) for group in groups if group)
    pending = {}  # object ref -> (actor slot, payload, attempt)
    busy = collections.Counter()  # actor slot -> calls pending on it

    def assign(slot):
      group, attempt = queue.popleft()
      for payload in group:
        ref = self._actors[slot].call.remote(method, tuple(payload))
        pending[ref] = (slot, payload, attempt)
        busy[slot] += 1

    for slot in range(len(self._actors)):
      if queue:
        assign(slot)
    while pending:
      (ref,), _ = ray.wait(list(pending), num_returns=1)
      slot, payload, attempt = pending.pop(ref)
      try:
        answer = ray.get(ref)
      except ray.exceptions.RayActorError:
        # Every call still pending on this actor fails the same way: take
        # them back now, as one group for a fresh actor.
        lost = [payload] + [pending.pop(r)[1] for r in
                            [r for r, entry in pending.items() if entry[0] == slot]]
        busy[slot] = 0
        if attempt >= MAX_ATTEMPTS:
          what = describe(lost) if describe else f'{len(lost)} calls of {method}'
          raise RuntimeError(f'{what}: their {self.name} died {attempt} times') from None
        queue.appendleft((lost, attempt + 1))
        self._actors[slot] = self._new(self._args[slot])
        assign(slot)
        continue
      except ray.exceptions.RayTaskError as error:
        raise RuntimeError(f'a {self.name} failed:\n{error}') from None
      busy[slot] -= 1
      if not busy[slot] and queue:
        assign(slot)
      yield answer

  def close(self) -> None:
    for actor in self._actors:
      self._ray.kill(actor)
    self._actors = []

  def __enter__(self):
    return self

  def __exit__(self, *unused):
    self.close()


def start(make: Callable, args_per_worker: Sequence[tuple], name: str,
          executor: str = 'local', address: Optional[str] = None, refuse: tuple = ()):
  """Processes ('local') or RayActors ('ray') running `make(*args)` each."""
  if executor == 'local':
    return Processes(make, args_per_worker, name, refuse)
  if executor == 'ray':
    return RayActors(make, args_per_worker, name, address,
                     num_cpus=len(args_per_worker) if address is None else None)
  raise ValueError(f'executor must be one of {ray_runtime.EXECUTORS}, got {executor!r}')
