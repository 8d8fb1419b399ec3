"""Rows that git history already holds: where they are, and reading them back.

A results directory is usually committed. When a controller is retired, its
rows are in the last commit as they are in the working tree, so a copy of
them in the tree would only repeat history and grow the repository with
every reship. These helpers find that commit for a file and read a file
back from any commit, with git itself (the one tool that knows the history).
"""
import gzip
import os
import subprocess


def _git(directory, *arguments):
  """git's stdout (bytes) run in `directory`, or None where git fails or is absent."""
  try:
    done = subprocess.run(("git",) + arguments, cwd=directory, capture_output=True,
                          check=False)
  except OSError:
    return None
  return done.stdout if done.returncode == 0 else None


def committed(path):
  """(commit, path inside the repository) when `path` is tracked and its bytes are
  the ones HEAD holds; None otherwise (no repository, untracked, modified)."""
  directory = os.path.dirname(os.path.abspath(path))
  top = _git(directory, "rev-parse", "--show-toplevel")
  if top is None:
    return None
  inside = os.path.relpath(os.path.realpath(path), os.path.realpath(top.decode().strip()))
  inside = inside.replace(os.sep, "/")
  if _git(directory, "ls-files", "--error-unmatch", "--", os.path.abspath(path)) is None:
    return None
  # `diff --quiet` compares the working file with HEAD: exit 1 where it differs.
  if _git(directory, "diff", "--quiet", "HEAD", "--", os.path.abspath(path)) is None:
    return None
  commit = _git(directory, "rev-parse", "HEAD")
  return (commit.decode().strip(), inside) if commit else None


def read(directory, commit, inside):
  """The text of `inside` at `commit` of the repository holding `directory`
  (a .gz file is decompressed).

  Raises:
    ValueError: if git cannot give it (a shallow clone, a commit not fetched).
  """
  data = _git(directory, "show", f"{commit}:{inside}")
  if data is None:
    raise ValueError(f"git cannot show {inside} at commit {commit[:12]} from {directory}: "
                     "it needs the repository's history (a full clone, not a shallow one)")
  if inside.endswith(".gz"):
    data = gzip.decompress(data)
  return data.decode()
