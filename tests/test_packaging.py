"""setup.py asks for ranges; constraints.txt pins what CI tests, inside them."""

import os
import re
import runpy
import subprocess
import sys

import pytest
import setuptools

requirements = pytest.importorskip('packaging.requirements')
utils = pytest.importorskip('packaging.utils')

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def setup_arguments(monkeypatch):
  captured = {}
  monkeypatch.setattr(setuptools, 'setup', lambda **kwargs: captured.update(kwargs))
  monkeypatch.chdir(REPO)
  runpy.run_path(os.path.join(REPO, 'setup.py'))
  return captured


def constraints():
  pins = {}
  with open(os.path.join(REPO, 'constraints.txt')) as f:
    for line in f:
      line = line.split('#', 1)[0].strip()
      if line:
        name, sep, version = line.partition('==')
        assert sep and version, f'constraints.txt: not an exact pin: {line!r}'
        pins[utils.canonicalize_name(name)] = version
  return pins


def test_requirements_are_ranges_and_ci_pins_each_inside_its_range(monkeypatch):
  arguments = setup_arguments(monkeypatch)
  listed = list(arguments['install_requires'])
  for extra in arguments['extras_require'].values():
    listed += extra
  assert {'test', 'ray', 'gym', 'import', 'video'} <= set(arguments['extras_require'])
  pins = constraints()
  for text in listed:
    requirement = requirements.Requirement(text)
    operators = {spec.operator for spec in requirement.specifier}
    assert operators == {'>=', '<'}, f'{text}: expected a range >=LOW,<HIGH'
    pinned = pins.get(utils.canonicalize_name(requirement.name))
    assert pinned is not None, f'{requirement.name} is not pinned in constraints.txt'
    assert requirement.specifier.contains(pinned, prereleases=True), (
        f'constraints.txt pins {requirement.name}=={pinned}, outside {text}')


def test_the_readme_and_ci_install_through_the_constraints():
  with open(os.path.join(REPO, 'README.md')) as f:
    readme = f.read()
  with open(os.path.join(REPO, '.ci', 'run')) as f:
    ci = f.read()
  installs = re.findall(r'^\s*python3 -m venv .*$', readme, flags=re.M)
  assert len(installs) == 2  # the main job, the tests
  for line in installs:
    assert 'pip install -c constraints.txt -e ' in line, line
  # CI runs the README's test command as written, then the integration tier.
  test_command = installs[1].split('&& pip install', 1)[1]
  assert 'pip install ' + test_command.strip() in ci
  assert '-m "not slow"' in test_command
  assert 'python -m pytest -q -n auto --dist loadfile -m slow tests' in ci


def test_the_tests_compile_into_one_persistent_cache_and_ci_gives_each_run_its_own():
  # Set by tests/conftest.py before anything imports JAX: this process has it.
  cache = os.environ['JAX_COMPILATION_CACHE_DIR']
  assert os.path.isdir(cache)
  assert os.environ['JAX_PERSISTENT_CACHE_MIN_COMPILE_TIME_SECS'] == '0'
  import jax  # pylint: disable=import-outside-toplevel
  assert jax.config.jax_compilation_cache_dir == cache
  with open(os.path.join(REPO, '.ci', 'run')) as f:
    ci = f.read()
  # Fresh for each CI run, exported before the first pytest so both tiers share it.
  assert ci.index('rm -rf .ci-xla-cache') < ci.index('export JAX_COMPILATION_CACHE_DIR=')
  assert ci.index('export JAX_COMPILATION_CACHE_DIR=') < ci.index('python -m pytest')


def test_the_tests_compile_unoptimised_unless_told_a_level(tmp_path):
  import conftest  # pylint: disable=import-outside-toplevel
  assert conftest.XLA_TEST_FLAG in os.environ['XLA_FLAGS'].split()
  assert conftest.with_test_xla_flag('') == '--xla_backend_optimization_level=0'
  assert conftest.with_test_xla_flag('--xla_cpu_use_thunk_runtime=false') == (
      '--xla_cpu_use_thunk_runtime=false --xla_backend_optimization_level=0')
  assert conftest.with_test_xla_flag('--xla_backend_optimization_level=2') == (
      '--xla_backend_optimization_level=2')
  # A worker process the tests start inherits it, and XLA accepts it.
  script = ('import os, jax; jax.numpy.ones(2).block_until_ready(); '
            'print(os.environ["XLA_FLAGS"])')
  done = subprocess.run([sys.executable, '-c', script], capture_output=True, text=True,
                        check=False, cwd=tmp_path)
  assert done.returncode == 0, done.stderr[-2000:]
  assert conftest.XLA_TEST_FLAG in done.stdout.split()


def test_pruning_the_cache_removes_the_oldest_files_past_the_limit(tmp_path):
  import conftest  # pylint: disable=import-outside-toplevel
  for age, name in enumerate(['newest', 'middle', 'oldest']):
    path = tmp_path / name
    path.write_bytes(b'x' * 100)
    os.utime(path, (1e9 - age * 1000, 1e9 - age * 1000))
  conftest.prune(str(tmp_path), limit=250)
  assert sorted(os.listdir(tmp_path)) == ['middle', 'newest']
  conftest.prune(str(tmp_path), limit=1000)
  assert sorted(os.listdir(tmp_path)) == ['middle', 'newest']
