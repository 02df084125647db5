"""The tree's structural rules as tests: module size, no import circles, the Frame seam,
FP_CONTRACT in every kernel file, no test naming a device and no test module importing another.

Each rule is a checker function over a folder; the tests run it on the real tree and on small synthetic trees
that break the rule (and that keep it), so a checker that cannot fail is caught too.
"""

import ast
import configparser
import pathlib
import re

REPO = pathlib.Path(__file__).resolve().parent.parent
MAX_LINES = 500  # a module does one job and stays under ~500 lines
# The package layout of setup.cfg, used where a tree has no setup.cfg.
PACKAGE_DIR = {"vfray": "host", "vfray.schedulers": "schedulers", "vfray.cl": "cl"}


# ---------------------------------------------------------------------------------------------------------------
# the checkers
# ---------------------------------------------------------------------------------------------------------------

def long_modules(root, folders=("host", "schedulers"), limit=MAX_LINES):
    """[(path relative to root, lines)] of every Python module under FOLDERS longer than LIMIT lines."""
    root = pathlib.Path(root)
    out = []
    for folder in folders:
        for path in sorted((root / folder).rglob("*.py")):
            n = len(path.read_text(encoding="utf-8").splitlines())
            if n > limit:
                out.append((path.relative_to(root).as_posix(), n))
    return out


def package_dirs(root):
    """{package name: folder} from setup.cfg's [options] package_dir (PACKAGE_DIR if the tree has none)."""
    root = pathlib.Path(root)
    mapping = dict(PACKAGE_DIR)
    cfg = root / "setup.cfg"
    if cfg.is_file():
        parser = configparser.ConfigParser()
        parser.read(cfg, encoding="utf-8")
        text = parser.get("options", "package_dir", fallback="")
        pairs = [line.split("=", 1) for line in text.splitlines() if "=" in line]
        if pairs:
            mapping = {name.strip(): folder.strip() for name, folder in pairs}
    return {name: root / folder for name, folder in mapping.items()}


def package_modules(roots):
    """{module name: (path, is_package)} of every .py file under each package folder in ROOTS."""
    mods = {}
    # the most specific package first: a folder mapped on its own is never named from its parent's folder
    for pkg in sorted(roots, key=lambda p: -p.count(".")):
        folder = roots[pkg]
        for path in sorted(folder.rglob("*.py")):
            parts = path.relative_to(folder).with_suffix("").parts
            if not all(p.isidentifier() for p in parts):
                continue
            is_pkg = parts[-1] == "__init__"
            name = ".".join((pkg,) + (parts[:-1] if is_pkg else parts))
            mods.setdefault(name, (path, is_pkg))
    return mods


def _known(name, mods):
    """The longest prefix of dotted NAME that is one of MODS (None for imports from outside the package)."""
    parts = name.split(".")
    for k in range(len(parts), 0, -1):
        candidate = ".".join(parts[:k])
        if candidate in mods:
            return candidate
    return None


def import_edges(mods):
    """{module: [(imported module, line)]}: every import of a package module, at any depth (inside functions,
    under `if`, under TYPE_CHECKING). `from P import x` is an import of P.x when that is a module, else of P;
    a parent package executed on the way to a submodule is not counted (every submodule would circle back)."""
    edges = {name: [] for name in mods}
    for name, (path, is_pkg) in mods.items():
        tree = ast.parse(path.read_text(encoding="utf-8"), str(path))
        package = name if is_pkg else name.rpartition(".")[0]
        for node in ast.walk(tree):
            if isinstance(node, ast.Import):
                targets = [alias.name for alias in node.names]
            elif isinstance(node, ast.ImportFrom):
                if node.level:
                    base = package.split(".")
                    base = base[:len(base) - (node.level - 1)]
                    base = ".".join(base + [node.module] if node.module else base)
                else:
                    base = node.module or ""
                targets = [f"{base}.{a.name}" if f"{base}.{a.name}" in mods else base for a in node.names]
            else:
                continue
            for target in targets:
                dst = _known(target, mods)
                if dst is not None and dst != name and (dst, node.lineno) not in edges[name]:
                    edges[name].append((dst, node.lineno))
        edges[name].sort(key=lambda edge: edge[1])
    return edges


def _strongly_connected(graph):
    """Tarjan's strongly connected components of {node: [successor]}, each a sorted list."""
    index, low, stack, on_stack, out = {}, {}, [], set(), []

    def visit(v):
        index[v] = low[v] = len(index)
        stack.append(v)
        on_stack.add(v)
        for w in graph[v]:
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on_stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on_stack.discard(w)
                comp.append(w)
                if w == v:
                    break
            out.append(sorted(comp))

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return out


def import_cycles(mods):
    """(circles, where, tangles): one shortest import circle [m0, m1, ..., m0] per tangle of modules that import
    each other (a strongly connected component), {(a, b): line} of each import, and each circle's tangle."""
    edges = import_edges(mods)
    graph = {a: sorted({b for b, _ in bs}) for a, bs in edges.items()}
    where = {}
    for a, bs in edges.items():
        for b, line in bs:
            where.setdefault((a, b), line)
    found_cycles = []
    for comp in _strongly_connected(graph):
        if len(comp) < 2:
            continue
        members, start = set(comp), comp[0]
        # breadth first from start, inside the component, back to start: the shortest circle through it
        prev, frontier, found = {start: None}, [start], None
        while frontier and found is None:
            nxt = []
            for a in frontier:
                for b in graph[a]:
                    if b == start:
                        found = a
                        break
                    if b in members and b not in prev:
                        prev[b] = a
                        nxt.append(b)
                if found is not None:
                    break
            frontier = nxt
        chain, v = [], found
        while v is not None:
            chain.append(v)
            v = prev[v]
        found_cycles.append((chain[::-1] + [start], comp))
    found_cycles.sort()
    return [c for c, _ in found_cycles], where, [t for _, t in found_cycles]


def describe_cycle(cycle, mods, where, root):
    """'a -> b (host/a.py:12) -> a (host/b.py:3)': each arrow names the import that makes it."""
    text = cycle[0]
    for a, b in zip(cycle, cycle[1:]):
        path = mods[a][0].relative_to(root).as_posix()
        text += f" -> {b} ({path}:{where[(a, b)]})"
    return text


RENDERER_USE = re.compile(r"\bframe\s*\.\s*renderer\b|getattr\(\s*frame\s*,\s*['\"]renderer['\"]")


# A scheduler's launch bookkeeping goes through the Frame (frame.wait, frame.launches, frame.busy_seconds).
LAUNCHER_USE = re.compile(r"\bframe\s*\.\s*launcher\b")


def renderer_uses(folder, pattern=RENDERER_USE):
    """['path:line: text'] of every use of `frame.renderer` (or PATTERN) in any text file under FOLDER."""
    folder = pathlib.Path(folder)
    out = []
    for path in sorted(p for p in folder.rglob("*") if p.is_file() and "__pycache__" not in p.parts):
        try:
            text = path.read_text(encoding="utf-8")
        except UnicodeDecodeError:
            continue
        for n, line in enumerate(text.splitlines(), 1):
            if pattern.search(line):
                out.append(f"{path.relative_to(folder.parent).as_posix()}:{n}: {line.strip()}")
    return out


FP_CONTRACT_OFF = re.compile(r"^[ \t]*#[ \t]*pragma[ \t]+OPENCL[ \t]+FP_CONTRACT[ \t]+OFF\b", re.M)


def _strip_c_comments(text):
    """TEXT without /* */ and // comments; line breaks kept so offsets map to the same lines."""
    text = re.sub(r"/\*.*?\*/", lambda m: "\n" * m.group().count("\n"), text, flags=re.S)
    return re.sub(r"//[^\n]*", "", text)


def missing_fp_contract(cl_dir):
    """['path: why'] of every cl/*.h and cl/*.cl without `#pragma OPENCL FP_CONTRACT OFF` ahead of its first
    `{` (a pragma after code leaves that code free to contract a*b+c into an FMA)."""
    cl_dir = pathlib.Path(cl_dir)
    out = []
    for path in sorted(list(cl_dir.glob("*.h")) + list(cl_dir.glob("*.cl"))):
        code = _strip_c_comments(path.read_text(encoding="utf-8"))
        name = path.relative_to(cl_dir.parent).as_posix()
        m = FP_CONTRACT_OFF.search(code)
        brace = code.find("{")
        if m is None:
            out.append(f"{name}: no #pragma OPENCL FP_CONTRACT OFF")
        elif 0 <= brace < m.start():
            out.append(f"{name}: #pragma OPENCL FP_CONTRACT OFF at line {code[:m.start()].count(chr(10)) + 1} comes "
                       f"after code (first '{{' at line {code[:brace].count(chr(10)) + 1})")
    return out


# A device spec is one word ("pocl", "PoCL", "cpu-pocl"): a string literal that is one word holding "pocl", or
# that passes one to --device, names a device; prose that mentions PoCL (a label, a docstring) does not.
_SPEC = re.compile(r"^\S*pocl\S*$|--device[= ]+\S*pocl", re.I)
# Only conftest.py names the suite's device; this file holds the rule's own examples; test_runtimes.py is the one
# stated exception: it tests device selection itself and compares two CPU runtimes where both build.
DEVICE_NAMING_ALLOWED = ("conftest.py", "test_architecture.py", "test_runtimes.py")
DEVICE_OPENERS = {"open_device", "find_device", "create_some_context"}


def _docstrings(tree):
    """ids of the docstring nodes of a module, its classes and functions."""
    out = set()
    for node in ast.walk(tree):
        if isinstance(node, (ast.Module, ast.ClassDef, ast.FunctionDef, ast.AsyncFunctionDef)) and node.body:
            first = node.body[0]
            if isinstance(first, ast.Expr) and isinstance(first.value, ast.Constant):
                out.add(id(first.value))
    return out


def device_names(tests_dir, allowed=DEVICE_NAMING_ALLOWED):
    """['path:line: what'] of every place a test file names or opens a device itself (instead of taking the
    `dev` or `device_spec` fixture): a device-spec string naming PoCL, a call of open_device / find_device /
    create_some_context, or the string PYOPENCL_CTX."""
    tests_dir = pathlib.Path(tests_dir)
    out = []
    for path in sorted(tests_dir.rglob("*.py")):
        if path.name in allowed and path.parent == tests_dir:
            continue
        name = path.relative_to(tests_dir.parent).as_posix()
        tree = ast.parse(path.read_text(encoding="utf-8"), str(path))
        docs = _docstrings(tree)
        for node in ast.walk(tree):
            if isinstance(node, ast.Constant) and isinstance(node.value, str) and id(node) not in docs:
                if _SPEC.search(node.value.strip()) or "PYOPENCL_CTX" in node.value:
                    out.append(f"{name}:{node.lineno}: {node.value!r}")
            elif isinstance(node, ast.Call):
                fn = node.func
                called = fn.id if isinstance(fn, ast.Name) else fn.attr if isinstance(fn, ast.Attribute) else None
                if called in DEVICE_OPENERS:
                    out.append(f"{name}:{node.lineno}: calls {called}()")
    return sorted(set(out), key=lambda s: (s.split(":")[0], int(s.split(":")[1])))


def cross_test_imports(tests_dir):
    """['path:line: module'] of every import of one test module by another (shared helpers live in helpers.py,
    conftest.py, meshgen.py or reference.py)."""
    tests_dir = pathlib.Path(tests_dir)
    out = []
    for path in sorted(tests_dir.rglob("*.py")):
        tree = ast.parse(path.read_text(encoding="utf-8"), str(path))
        for node in ast.walk(tree):
            if isinstance(node, ast.Import):
                names = [alias.name for alias in node.names]
            elif isinstance(node, ast.ImportFrom) and node.module:
                names = [node.module]
            else:
                continue
            for module in names:
                if module.split(".")[-1].startswith("test_"):
                    out.append(f"{path.relative_to(tests_dir.parent).as_posix()}:{node.lineno}: {module}")
    return out


def coordinator_uses(root, folders=("host", "schedulers", "scripts")):
    """['path:line: what'] of every `x.coordinator` or getattr(x, "coordinator") in the Python under FOLDERS: the
    Renderer chooses its frame runner itself (vfray.parallel.runner_for); nothing hangs one on it."""
    root = pathlib.Path(root)
    out = []
    for folder in folders:
        for path in sorted((root / folder).rglob("*.py")):
            tree = ast.parse(path.read_text(encoding="utf-8"), str(path))
            name = path.relative_to(root).as_posix()
            for node in ast.walk(tree):
                if isinstance(node, ast.Attribute) and node.attr == "coordinator":
                    out.append(f"{name}:{node.lineno}: .coordinator")
                elif (isinstance(node, ast.Call) and isinstance(node.func, ast.Name) and node.func.id in
                      ("getattr", "setattr", "hasattr") and len(node.args) > 1
                      and isinstance(node.args[1], ast.Constant) and node.args[1].value == "coordinator"):
                    out.append(f"{name}:{node.lineno}: {node.func.id}(..., 'coordinator')")
    return out


def renderer_private_methods(api_path):
    """The names of vfray.Renderer's private methods (one underscore), read from its class in API_PATH."""
    tree = ast.parse(pathlib.Path(api_path).read_text(encoding="utf-8"))
    cls = next(n for n in tree.body if isinstance(n, ast.ClassDef) and n.name == "Renderer")
    return {f.name for f in cls.body if isinstance(f, (ast.FunctionDef, ast.AsyncFunctionDef))
            and f.name.startswith("_") and not f.name.startswith("__")}


def private_renderer_calls(root, private, owner="host/api.py", folders=("host", "schedulers", "scripts", "tests")):
    """['path:line: name'] of every call of a Renderer private method (PRIVATE) outside OWNER, the module that
    holds the Renderer: the MPI runners and the command line use its public calls only."""
    root = pathlib.Path(root)
    out = []
    for folder in folders:
        for path in sorted((root / folder).rglob("*.py")):
            name = path.relative_to(root).as_posix()
            if name == owner:
                continue
            tree = ast.parse(path.read_text(encoding="utf-8"), str(path))
            for node in ast.walk(tree):
                if (isinstance(node, ast.Call) and isinstance(node.func, ast.Attribute) and node.func.attr in private
                        and not (isinstance(node.func.value, ast.Name) and node.func.value.id == "self")):
                    out.append(f"{name}:{node.lineno}: {node.func.attr}()")
    return out


BUDGET_MODULES = ("host/blocks.py", "host/pipeline.py", "host/study/measuring.py")


def scheduler_names_in(root, names, modules=BUDGET_MODULES):
    """['path:line: text'] of every string in MODULES that is a scheduler's name (NAMES), or a comparison with
    one: the band budget asks each scheduler for its footprint instead of knowing them by name."""
    root = pathlib.Path(root)
    out = []
    for rel in modules:
        path = root / rel
        if not path.is_file():
            continue
        tree = ast.parse(path.read_text(encoding="utf-8"), str(path))
        for node in ast.walk(tree):
            if isinstance(node, ast.Constant) and isinstance(node.value, str) and node.value.strip() in names:
                out.append(f"{rel}:{node.lineno}: {node.value!r}")
    return out


# ---------------------------------------------------------------------------------------------------------------
# the rules on the real tree
# ---------------------------------------------------------------------------------------------------------------

def test_no_module_over_500_lines():
    long = long_modules(REPO)
    assert not long, (f"modules over {MAX_LINES} lines (one job per module; a second job makes a package): "
                      + ", ".join(f"{path} ({n} lines)" for path, n in long))


def test_no_import_circles():
    mods = package_modules(package_dirs(REPO))
    assert {"vfray", "vfray.schedulers", "vfray.cl"} <= set(mods), sorted(mods)  # the layout was read
    cycles, where, tangles = import_cycles(mods)
    assert not cycles, ("import circles (imports inside functions count; move the shared helper down): "
                        + "; ".join(f"{describe_cycle(c, mods, where, REPO)} [the tangle: {', '.join(t)}]"
                                    for c, t in zip(cycles, tangles)))


def test_schedulers_never_see_the_renderer():
    uses = renderer_uses(REPO / "schedulers")
    assert not uses, ("schedulers reach through the Frame to the renderer (a scheduler sees a Frame, never the "
                      "renderer behind it): " + "; ".join(uses))


def test_nothing_hangs_a_coordinator_on_the_renderer():
    uses = coordinator_uses(REPO)
    assert not uses, "a frame runner hung on the Renderer (it chooses its own: vfray.parallel): " + "; ".join(uses)


def test_no_private_renderer_calls_from_outside():
    private = renderer_private_methods(REPO / "host" / "api.py")
    assert {"_frame", "_build"} <= private, private   # the class was read
    calls = private_renderer_calls(REPO, private)
    assert not calls, "Renderer internals called from outside vfray.api (use its public calls): " + "; ".join(calls)


def test_schedulers_keep_launch_books_through_the_frame():
    uses = renderer_uses(REPO / "schedulers", LAUNCHER_USE)
    assert not uses, ("schedulers read the launcher's events or counts (use frame.wait, frame.launches, "
                      "frame.busy_seconds): " + "; ".join(uses))


def test_no_scheduler_names_in_the_budget():
    import vfray.schedulers as S

    found = scheduler_names_in(REPO, set(S.names()))
    assert not found, "the budget names schedulers (ask Scheduler.footprint instead): " + "; ".join(found)


def test_every_kernel_file_turns_fp_contract_off():
    assert list((REPO / "cl").glob("*.h")) and list((REPO / "cl").glob("*.cl"))
    bad = missing_fp_contract(REPO / "cl")
    assert not bad, "kernel files that let the compiler fuse multiply-adds: " + "; ".join(bad)


def test_no_test_names_a_device():
    named = device_names(REPO / "tests")
    assert not named, ("tests that name or open a device themselves (take the `dev` or `device_spec` fixture: "
                       "PYOPENCL_CTX is read in conftest.py only): " + "; ".join(named))


def test_no_test_imports_another():
    imports = cross_test_imports(REPO / "tests")
    assert not imports, "test modules importing other test modules (move the helper to tests/helpers.py): " + "; ".join(
        imports)


# ---------------------------------------------------------------------------------------------------------------
# the checkers on synthetic trees
# ---------------------------------------------------------------------------------------------------------------

def _write(root, files):
    for rel, text in files.items():
        path = root / rel
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(text, encoding="utf-8")
    return root


def test_long_modules_checker(tmp_path):
    _write(tmp_path, {"host/ok.py": "x = 1\n" * MAX_LINES, "host/study/big.py": "x = 1\n" * (MAX_LINES + 1),
                      "schedulers/huge.py": "\n" * 900, "scripts/long.py": "x = 1\n" * 2000,
                      "host/data/notes.txt": "x\n" * 2000})
    assert long_modules(tmp_path) == [("host/study/big.py", MAX_LINES + 1), ("schedulers/huge.py", 900)]


CIRCLE_TREE = {
    "setup.cfg": "[options]\npackage_dir =\n    vfray = host\n    vfray.schedulers = schedulers\n    vfray.cl = cl\n",
    "host/__init__.py": "from .errors import Error\n",
    "host/errors.py": "class Error(Exception):\n    pass\n",
    "host/render.py": ("import numpy\nfrom . import errors\n\n\ndef render():\n"
                       "    from vfray.schedulers import create  # inside a function: still an import\n"
                       "    return create\n"),
    "host/cli.py": "def main():\n    from .study import run\n    return run\n",
    "host/study/__init__.py": "from .run import run\n",
    "host/study/run.py": "from .. import cli\n\n\ndef run():\n    return cli\n",
    "schedulers/__init__.py": "from .base import create\nfrom . import ray\n",
    "schedulers/base.py": "from vfray.errors import Error\n\n\ndef create():\n    pass\n",
    "schedulers/ray.py": "from .base import create\nimport vfray.render as R\n",
    "cl/__init__.py": "",
}


def test_import_cycle_checker_finds_every_circle(tmp_path):
    _write(tmp_path, CIRCLE_TREE)
    mods = package_modules(package_dirs(tmp_path))
    assert set(mods) == {"vfray", "vfray.errors", "vfray.render", "vfray.cli", "vfray.study", "vfray.study.run",
                         "vfray.schedulers", "vfray.schedulers.base", "vfray.schedulers.ray", "vfray.cl"}
    edges = import_edges(mods)
    assert edges["vfray.render"] == [("vfray.errors", 2), ("vfray.schedulers", 6)]  # numpy is not the package's
    assert edges["vfray.study.run"] == [("vfray.cli", 1)]  # `from .. import cli`: a module, not the package
    assert edges["vfray.schedulers.ray"] == [("vfray.schedulers.base", 1), ("vfray.render", 2)]
    cycles, where, tangles = import_cycles(mods)
    # `from .study import run` imports the module vfray.study.run (whatever study/__init__ binds to `run`)
    assert cycles == [["vfray.cli", "vfray.study.run", "vfray.cli"],
                      ["vfray.render", "vfray.schedulers", "vfray.schedulers.ray", "vfray.render"]]
    assert tangles == [["vfray.cli", "vfray.study.run"],
                       ["vfray.render", "vfray.schedulers", "vfray.schedulers.ray"]]
    assert describe_cycle(cycles[1], mods, where, tmp_path) == (
        "vfray.render -> vfray.schedulers (host/render.py:6) -> vfray.schedulers.ray (schedulers/__init__.py:2)"
        " -> vfray.render (schedulers/ray.py:2)")


def test_import_cycle_checker_passes_a_clean_tree(tmp_path):
    tree = dict(CIRCLE_TREE)
    # the shared helper moved down: ray no longer imports render; study.run no longer imports cli
    tree["schedulers/ray.py"] = "from .base import create\nfrom vfray import errors\n"
    tree["host/study/run.py"] = "from ..errors import Error\n\n\ndef run():\n    return Error\n"
    _write(tmp_path, tree)
    mods = package_modules(package_dirs(tmp_path))
    assert import_cycles(mods) == ([], {("vfray", "vfray.errors"): 1, ("vfray.render", "vfray.errors"): 2,
                                        ("vfray.render", "vfray.schedulers"): 6, ("vfray.cli", "vfray.study.run"): 2,
                                        ("vfray.study", "vfray.study.run"): 1,
                                        ("vfray.study.run", "vfray.errors"): 1,
                                        ("vfray.schedulers", "vfray.schedulers.base"): 1,
                                        ("vfray.schedulers", "vfray.schedulers.ray"): 2,
                                        ("vfray.schedulers.base", "vfray.errors"): 1,
                                        ("vfray.schedulers.ray", "vfray.schedulers.base"): 1,
                                        ("vfray.schedulers.ray", "vfray.errors"): 2}, [])


def test_renderer_use_checker(tmp_path):
    folder = _write(tmp_path, {
        "schedulers/ok.py": "def trace(self, frame):\n    return frame.launch('x') + frame.renderer_stats\n",
        "schedulers/bad.py": "def trace(self, frame):\n    r = frame.renderer\n    q = frame . renderer.queue\n",
        "schedulers/sneaky.py": "def trace(self, frame):\n    return getattr(frame, 'renderer')\n",
        "schedulers/README.md": "Never write frame.renderer here.\n",
    }) / "schedulers"
    assert renderer_uses(folder) == ["schedulers/README.md:1: Never write frame.renderer here.",
                                     "schedulers/bad.py:2: r = frame.renderer",
                                     "schedulers/bad.py:3: q = frame . renderer.queue",
                                     "schedulers/sneaky.py:2: return getattr(frame, 'renderer')"]


def test_launcher_use_checker(tmp_path):
    folder = _write(tmp_path, {
        "schedulers/ok.py": "def trace(self, frame):\n    frame.wait('traverse')\n    return frame.launches('x')\n",
        "schedulers/bad.py": "def trace(self, frame):\n    return frame.launcher.counts['traverse']\n",
    }) / "schedulers"
    assert renderer_uses(folder, LAUNCHER_USE) == ["schedulers/bad.py:2: return frame.launcher.counts['traverse']"]


def test_scheduler_names_checker(tmp_path):
    root = _write(tmp_path, {
        "host/blocks.py": "def f(s):\n    if s == 'tile':\n        return 4  # the tile scheduler\n",
        "host/pipeline.py": "x = {'ray': 1}\ny = 'a ray segment'\n",
    })
    assert scheduler_names_in(root, {"tile", "ray"}) == ["host/blocks.py:2: 'tile'", "host/pipeline.py:1: 'ray'"]


def test_coordinator_checker(tmp_path):
    root = _write(tmp_path, {
        "host/ok.py": "def f(r):\n    return r.runner.frame(a, s), r.coordinates\n",
        "host/bad.py": "def f(r, c):\n    r.coordinator = c\n    return getattr(r, 'coordinator', None)\n",
        "scripts/x.py": "setattr(r, 'coordinator', 1)\n",
    })
    assert coordinator_uses(root) == ["host/bad.py:2: .coordinator", "host/bad.py:3: getattr(..., 'coordinator')",
                                      "scripts/x.py:1: setattr(..., 'coordinator')"]


def test_private_renderer_call_checker(tmp_path):
    root = _write(tmp_path, {
        "host/api.py": ("class Renderer:\n    def _frame(self):\n        return self._build()\n\n"
                        "    def _build(self):\n        pass\n\n    def render(self):\n        pass\n"),
        "host/mpi.py": "def serve(renderer):\n    renderer._frame()\n    renderer.render()\n",
        "tests/test_x.py": "def test_a(r):\n    r._build()\n    r._other()\n",
    })
    private = renderer_private_methods(root / "host" / "api.py")
    assert private == {"_frame", "_build"}
    assert private_renderer_calls(root, private) == ["host/mpi.py:2: _frame()", "tests/test_x.py:2: _build()"]


def test_fp_contract_checker(tmp_path):
    folder = _write(tmp_path, {
        "cl/vf_ok.h": "// one stage\n#pragma OPENCL FP_CONTRACT OFF\nfloat f(float a) { return a * a + a; }\n",
        "cl/vf_ok.cl": '#include "vf_ok.h"\n  #  pragma   OPENCL FP_CONTRACT OFF\n__kernel void k() {}\n',
        "cl/vf_none.h": "float f(float a) { return a * a + a; }\n",
        "cl/vf_commented.cl": "// #pragma OPENCL FP_CONTRACT OFF\n/*\n#pragma OPENCL FP_CONTRACT OFF\n*/\n",
        "cl/vf_on.h": "#pragma OPENCL FP_CONTRACT ON\n",
        "cl/vf_late.h": "float f(float a) {\n    return a * a + a;\n}\n#pragma OPENCL FP_CONTRACT OFF\n",
        "cl/notes.txt": "no pragma in a text file\n",
    }) / "cl"
    assert missing_fp_contract(folder) == [
        "cl/vf_commented.cl: no #pragma OPENCL FP_CONTRACT OFF",
        "cl/vf_late.h: #pragma OPENCL FP_CONTRACT OFF at line 4 comes after code (first '{' at line 1)",
        "cl/vf_none.h: no #pragma OPENCL FP_CONTRACT OFF",
        "cl/vf_on.h: no #pragma OPENCL FP_CONTRACT OFF",
    ]


def test_device_naming_checker(tmp_path):
    spec = "po" + "cl"  # spelled apart so that this file's own literals stay examples, not uses
    folder = _write(tmp_path, {
        "tests/conftest.py": f"SPEC = '{spec}'\nfrom vfray.device import open_device\nopen_device(SPEC)\n",
        "tests/test_ok.py": ('"""Runs on PoCL or on PYOPENCL_CTX."""\n\n\ndef test_a(dev, device_spec):\n'
                             '    """PoCL, or whatever the suite was given."""\n'
                             '    print("max error (PoCL, %d pairs)" % 3)\n    return render(m, c, t, "ray", dev)\n'),
        "tests/test_bad.py": (f'def test_a():\n    render(m, c, t, "ray", "{spec}")\n'
                              f'    main(["render", "m.vtu", "--device", "{spec.upper()}"])\n'
                              f'    run("vfray render m.vtu --device={spec}")\n'
                              '    import os\n    os.environ.get("PYOPENCL_CTX")\n'
                              '    vfray.device.open_device(spec)\n    find_device()\n'),
        "tests/sub/test_deep.py": f'DEVICE = "cpu-{spec}"\n',
    }) / "tests"
    assert device_names(folder) == [
        "tests/sub/test_deep.py:1: 'cpu-pocl'",
        "tests/test_bad.py:2: 'pocl'",
        "tests/test_bad.py:3: 'POCL'",
        "tests/test_bad.py:4: 'vfray render m.vtu --device=pocl'",
        "tests/test_bad.py:6: 'PYOPENCL_CTX'",
        "tests/test_bad.py:7: calls open_device()",
        "tests/test_bad.py:8: calls find_device()",
    ]


def test_cross_test_imports_checker(tmp_path):
    folder = _write(tmp_path, {
        "tests/helpers.py": "TOL = 2e-4\n",
        "tests/test_a.py": "import meshgen\nfrom helpers import TOL\n\n\ndef test_a():\n    from reference import x\n",
        "tests/test_b.py": "from test_a import TOL\n\n\ndef test_b():\n    import test_a as a\n",
        "tests/sub/test_c.py": "from tests.test_b import x\n",
    }) / "tests"
    assert cross_test_imports(folder) == ["tests/sub/test_c.py:1: tests.test_b", "tests/test_b.py:1: test_a",
                                           "tests/test_b.py:5: test_a"]
