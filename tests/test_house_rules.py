"""The rules of the house, read from the source (docs/design_history.md, "Rooms").

Every room (package folder) holds at most 15 modules, no function runs over
80 lines, the world never imports the learner or the experiments, the
learner never imports the experiments, and no import circle runs between
modules, counting imports inside functions. Each rule's checker is tried on
a toy package first, so that a checker that cannot fail is caught.
"""
import ast
import os

import pytest

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
PACKAGES = ("cassie_suite", "agents", "protocols")
MAX_MODULES = 15
MAX_FUNCTION_LINES = 80


def _modules(root, packages):
  """{dotted module name: path} of every .py file under the packages."""
  found = {}
  for package in packages:
    for folder, dirs, files in os.walk(os.path.join(root, package)):
      dirs[:] = [d for d in dirs if d != "__pycache__"]
      for name in files:
        if name.endswith(".py"):
          path = os.path.join(folder, name)
          dotted = os.path.relpath(path, root)[:-3].replace(os.sep, ".")
          found[dotted[:-len(".__init__")] if dotted.endswith(".__init__") else dotted] = path
  return found


def _imports(path, dotted, known):
  """The known modules that module `dotted` (at `path`) imports, anywhere in it."""
  package = dotted if path.endswith("__init__.py") else dotted.rpartition(".")[0]
  names = set()
  for node in ast.walk(ast.parse(open(path).read())):
    if isinstance(node, ast.Import):
      names.update(alias.name for alias in node.names)
    elif isinstance(node, ast.ImportFrom):
      base = node.module or ""
      if node.level:
        base = ".".join(package.split(".")[:len(package.split(".")) - node.level + 1]
                        + ([base] if base else []))
      names.add(base)
      names.update(f"{base}.{alias.name}" for alias in node.names)
  # `import a.b.c` also imports a and a.b: the packages' __init__s are light,
  # and counting them would make every module import its own package.
  return {n for n in names if n in known and n != dotted and not dotted.startswith(n + ".")}


def _cycle(graph):
  """One import circle in {module: imported modules} as a list, or None."""
  state, stack = {}, []

  def visit(node):
    state[node] = "open"
    stack.append(node)
    for nxt in sorted(graph.get(node, ())):
      if state.get(nxt) == "open":
        return stack[stack.index(nxt):] + [nxt]
      if nxt not in state:
        found = visit(nxt)
        if found:
          return found
    stack.pop()
    state[node] = "done"
    return None

  for node in sorted(graph):
    if node not in state:
      found = visit(node)
      if found:
        return found
  return None


def _graph(root, packages):
  known = _modules(root, packages)
  return {m: _imports(p, m, known) for m, p in known.items()}


def _crowded_rooms(root, packages):
  rooms = {}
  for dotted, path in _modules(root, packages).items():
    if not path.endswith("__init__.py"):
      rooms.setdefault(os.path.dirname(path), []).append(dotted)
  return {os.path.relpath(folder, root): len(m) for folder, m in rooms.items()
          if len(m) > MAX_MODULES}


def _long_functions(root, packages):
  long = []
  for dotted, path in _modules(root, packages).items():
    for node in ast.walk(ast.parse(open(path).read())):
      if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
        lines = node.end_lineno - node.lineno + 1
        if lines > MAX_FUNCTION_LINES:
          long.append((dotted, node.name, lines))
  return long


def _write(root, files):
  for name, text in files.items():
    path = os.path.join(root, name)
    os.makedirs(os.path.dirname(path), exist_ok=True)
    with open(path, "w") as f:
      f.write(text)


def test_the_checkers_find_a_circle_a_crowded_room_and_a_long_function(tmp_path):
  long_body = "".join(f"  x{i} = {i}\n" for i in range(MAX_FUNCTION_LINES))
  _write(str(tmp_path), {
      "toy/__init__.py": "",
      "toy/a.py": "from toy import b\n",
      "toy/b.py": "def late():\n  from toy import c\n",
      "toy/c.py": "import toy.a\n",
      "toy/d.py": "from . import a\n",
      "toy/long.py": f"def long():\n{long_body}",
      **{f"toy/many/m{i}.py": "" for i in range(MAX_MODULES + 1)},
  })
  graph = _graph(str(tmp_path), ("toy",))
  assert graph["toy.d"] == {"toy.a"}  # a relative import is read too
  assert _cycle(graph) == ["toy.a", "toy.b", "toy.c", "toy.a"]  # through a late import
  assert _crowded_rooms(str(tmp_path), ("toy",)) == {os.path.join("toy", "many"): 16}
  assert _long_functions(str(tmp_path), ("toy",)) == [("toy.long", "long", 81)]
  del graph["toy.c"]
  assert _cycle(graph) is None


def test_no_import_circle_between_modules():
  assert _cycle(_graph(ROOT, PACKAGES)) is None


@pytest.mark.parametrize("lower, upper", [("cassie_suite", "agents"),
                                          ("cassie_suite", "protocols"),
                                          ("agents", "protocols")])
def test_a_layer_never_imports_the_layers_above_it(lower, upper):
  graph = _graph(ROOT, PACKAGES)
  assert not {m: sorted(i for i in imports if i.split(".")[0] == upper)
              for m, imports in graph.items()
              if m.split(".")[0] == lower and any(i.split(".")[0] == upper for i in imports)}


def test_every_room_holds_few_modules_and_every_function_fits_a_screen():
  assert _crowded_rooms(ROOT, PACKAGES) == {}
  assert _long_functions(ROOT, PACKAGES) == []
