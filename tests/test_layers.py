"""The import graph of ``aerial_ldp``, built from the source: layers point one way.

Every ``import`` / ``from ... import`` in every module (function-level ones
too) is an edge. Checked: the library never imports ``data_synth`` or
``pipelines``; no package imports a higher layer (``cli`` -> ``georef`` ->
``ld``/``frontend``/``geo``/``io`` -> ``solvers``/``ransac``/``camera``);
no import cycle between the library's modules; no private (``_name``)
module or name imported from outside the package that holds it (the
library's top-level ``_validate`` is shared by all of it; ``solvers._so3``
only by ``solvers``). The checker itself is tested
on a small fake tree, so each rule is known to fire.
"""

from __future__ import annotations

import ast
from dataclasses import dataclass
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]

# rank of each subpackage (a module imports only its own rank or lower ones);
# the camera package and the top-level modules (errors, _validate, ...) are the
# bottom layer
LAYERS = {
    "cli": 4,
    "georef": 3,
    "ld": 2, "frontend": 2, "geo": 2, "io": 2, "compare": 2, "baselines": 2,
    "solvers": 1, "ransac": 1,
    "camera": 0,
}
BOTTOM = 0
FORBIDDEN_ROOTS = ("data_synth", "pipelines")


@dataclass(frozen=True)
class Edge:
    src: str      # importing module, dotted
    dst: str      # imported module, dotted (resolved)
    names: tuple  # names taken from it by `from dst import ...`
    line: int


def module_name(root: Path, path: Path) -> str:
    rel = path.relative_to(root.parent).with_suffix("")
    parts = list(rel.parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


def import_edges(root: Path) -> tuple[set[str], list[Edge]]:
    """(modules, edges) of the package at ``root``: ast over every .py under it."""
    modules: dict[str, Path] = {module_name(root, p): p for p in sorted(root.rglob("*.py"))}
    edges: list[Edge] = []
    for mod, path in modules.items():
        is_pkg = path.name == "__init__.py"
        tree = ast.parse(path.read_text(), filename=str(path))
        for node in ast.walk(tree):
            if isinstance(node, ast.Import):
                for alias in node.names:
                    edges.append(Edge(mod, alias.name, (), node.lineno))
            elif isinstance(node, ast.ImportFrom):
                if node.level:
                    base = mod.split(".") if is_pkg else mod.split(".")[:-1]
                    base = base[: len(base) - (node.level - 1)]
                    dst = ".".join(base + ([node.module] if node.module else []))
                else:
                    dst = node.module or ""
                names = tuple(a.name for a in node.names)
                # `from pkg import sub` imports the module pkg.sub when it exists
                subs = [n for n in names if f"{dst}.{n}" in modules]
                for n in subs:
                    edges.append(Edge(mod, f"{dst}.{n}", (), node.lineno))
                rest = tuple(n for n in names if n not in subs)
                if rest or not subs:
                    edges.append(Edge(mod, dst, rest, node.lineno))
    return set(modules), edges


def _package(mod: str) -> str:
    """The layer name of a module: its subpackage (``aerial_ldp.ld.search`` -> ``ld``);
    top-level modules (errors, _validate) are ''."""
    parts = mod.split(".")
    if len(parts) < 2:
        return "__root__"
    name = parts[1]
    if name in LAYERS:
        return name
    return ""


def _rank(mod: str) -> int:
    if _package(mod) == "__root__":
        return max(LAYERS.values()) + 1  # the package's __init__ is the public facade
    return LAYERS.get(_package(mod), BOTTOM)


def _owner(mod: str, modules: set[str]) -> str:
    """The longest library module that ``mod`` (a module or module.attr) names."""
    parts = mod.split(".")
    while parts and ".".join(parts) not in modules:
        parts.pop()
    return ".".join(parts)


def _parent(mod: str, modules: set[str]) -> str:
    """The package that holds ``mod`` (a package's parent for a package's __init__)."""
    return mod.rsplit(".", 1)[0] if "." in mod else mod


def _inside(src: str, package: str) -> bool:
    return src == package or src.startswith(package + ".")


def violations(root: Path) -> list[str]:
    """Every broken rule in the package at ``root``, one line each (empty: all good)."""
    top = root.name
    modules, edges = import_edges(root)
    found: list[str] = []
    graph: dict[str, set[str]] = {m: set() for m in modules}
    for e in edges:
        where = f"{e.src} (line {e.line})"
        if e.dst.split(".")[0] in FORBIDDEN_ROOTS:
            found.append(f"{where} imports {e.dst}: the library never imports {e.dst.split('.')[0]}")
            continue
        if e.dst.split(".")[0] != top:
            continue
        dst = _owner(e.dst, modules)
        if not dst:
            found.append(f"{where} imports {e.dst}, which is not a module of {top}")
            continue
        graph[e.src].add(dst)
        metadata_only = e.names and all(n.startswith("__") for n in e.names)  # __version__
        if _rank(dst) > _rank(e.src) and not metadata_only:
            found.append(f"{where} imports {dst}: layer {_package(dst) or 'top'} is above "
                         f"{_package(e.src) or 'top'}")
        # a private module is private to the package that holds it, a private
        # name to its module's package: importable from inside, not from outside
        private_mod = [i for i, p in enumerate(dst.split(".")) if p.startswith("_")
                       and not p.startswith("__")]
        if private_mod:
            holder = ".".join(dst.split(".")[:private_mod[0]])
            if not _inside(e.src, holder):
                found.append(f"{where} imports the private module {dst} from outside {holder}")
        private_names = [n for n in e.names if n.startswith("_") and not n.startswith("__")]
        holder = dst if any(m.startswith(dst + ".") for m in modules) else _parent(dst, modules)
        if private_names and not _inside(e.src, holder):
            found.append(f"{where} imports private {', '.join(private_names)} from {dst}")
    found += [f"import cycle: {' -> '.join(c)}" for c in _cycles(graph)]
    return found


def _cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """One cycle per strongly connected component of more than one module (Tarjan)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on: set[str] = set()
    out: list[list[str]] = []
    counter = [0]

    def visit(v: str) -> None:
        index[v] = low[v] = counter[0]
        counter[0] += 1
        stack.append(v)
        on.add(v)
        for w in sorted(graph.get(v, ())):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1 or v in graph.get(v, ()):
                out.append(sorted(comp) + [sorted(comp)[0]])

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return out


def test_aerial_ldp_layers_point_one_way():
    assert (REPO / "aerial_ldp" / "__init__.py").exists()
    problems = violations(REPO / "aerial_ldp")
    assert not problems, "\n".join(problems)


def test_the_graph_sees_function_level_imports():
    # the checker would be blind if it only read module-level imports
    modules, edges = import_edges(REPO / "aerial_ldp")
    assert "aerial_ldp.georef.batch" in modules
    assert any(e.src == "aerial_ldp.cli.georef" and e.dst == "aerial_ldp.georef" for e in edges)


def _write(root: Path, files: dict[str, str]) -> Path:
    for rel, text in files.items():
        p = root / rel
        p.parent.mkdir(parents=True, exist_ok=True)
        p.write_text(text)
    return root / "aerial_ldp"


_GOOD = {
    "aerial_ldp/__init__.py": "",
    "aerial_ldp/camera.py": "import numpy\n",
    "aerial_ldp/solvers/__init__.py": "from aerial_ldp.solvers.p3p import p3p\n",
    "aerial_ldp/solvers/p3p.py": "from aerial_ldp.camera import Camera\n"
                                 "from aerial_ldp.solvers import _so3\n",
    "aerial_ldp/solvers/_so3.py": "",
    "aerial_ldp/ld/__init__.py": "",
    "aerial_ldp/ld/locate.py": "from aerial_ldp.solvers import p3p\nfrom .options import X\n",
    "aerial_ldp/ld/options.py": "X = 1\n",
    "aerial_ldp/cli/__init__.py": "",
    "aerial_ldp/cli/main.py": "def f():\n    from aerial_ldp.ld.locate import p3p\n",
}


def test_checker_passes_a_clean_tree(tmp_path):
    assert violations(_write(tmp_path, _GOOD)) == []


@pytest.mark.parametrize("rel, text, expected", [
    ("aerial_ldp/ld/locate.py", "def f():\n    import pipelines.demo\n", "never imports pipelines"),
    ("aerial_ldp/camera.py", "from data_synth.world import World\n", "never imports data_synth"),
    ("aerial_ldp/solvers/p3p.py", "def f():\n    from aerial_ldp.ld import locate\n",
     "layer ld is above solvers"),
    ("aerial_ldp/ld/options.py", "from aerial_ldp.cli.main import f\n", "layer cli is above ld"),
    ("aerial_ldp/ld/options.py", "from aerial_ldp.ld.locate import p3p\n", "import cycle"),
    ("aerial_ldp/ld/options.py", "from aerial_ldp.solvers._so3 import exp\n",
     "private module aerial_ldp.solvers._so3 from outside aerial_ldp.solvers"),
    ("aerial_ldp/ld/options.py", "from aerial_ldp.solvers.p3p import _core\n",
     "private _core from aerial_ldp.solvers.p3p"),
])
def test_checker_catches_each_broken_rule(tmp_path, rel, text, expected):
    files = dict(_GOOD)
    files[rel] = files[rel] + text if rel in files else text
    problems = violations(_write(tmp_path, files))
    assert any(expected in p for p in problems), problems
