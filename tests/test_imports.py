"""The package's modules import one another one way: no cycles.

The graph is read from the modules' source (``ast``), not from what Python
happens to import at run time, and it counts every import of a spheremap
module wherever it stands: at module level, inside a function (a deferred
import that closes a cycle is the same dependency, only hidden) or under
``TYPE_CHECKING``. Run as a script with a folder to check another tree::

    python tests/test_imports.py /path/to/python/spheremap
"""

import ast
import sys
from pathlib import Path
from typing import Dict, List, Optional, Set, Tuple

PACKAGE = "spheremap"

#: Edges left out of the check, each with the reason (none today).
EXEMPT: Set[Tuple[str, str]] = set()


def module_name(path: Path, package: str = PACKAGE, folder: Optional[Path] = None) -> str:
    """The dotted name of the module at ``path`` (``folder`` is the package's, default its parent)."""
    parts = path.relative_to(folder or path.parent).with_suffix("").parts
    if parts[-1] == "__init__":
        parts = parts[:-1]
    return ".".join((package,) + parts)


def import_graph(folder: Path, package: str = PACKAGE) -> Dict[str, Set[str]]:
    """Each module of the package in ``folder`` (subpackages included) and the package modules its source imports.

    Compiled modules (``_core``, named by their ``.pyi`` stubs) are nodes
    that import nothing. As for any import system, importing ``a.b`` first
    runs ``a/__init__.py``; that implicit edge to a parent package is not
    counted (every module would otherwise depend on the package's
    ``__init__``, which imports them all back).
    """
    modules = {module_name(p, package, folder): p for p in sorted(folder.rglob("*.py"))}
    compiled = {module_name(p, package, folder) for p in folder.rglob("*.pyi")} - set(modules)
    graph: Dict[str, Set[str]] = {name: set() for name in sorted(set(modules) | compiled)}
    known = set(graph)

    def add(name: str, dotted: str) -> None:
        if dotted in known and dotted != name:
            graph[name].add(dotted)

    for name, path in modules.items():
        tree = ast.parse(path.read_text(), filename=str(path))
        # The package a relative import starts from: the module itself if it is a package's __init__.
        here = name.split(".") if path.name == "__init__.py" else name.split(".")[:-1]
        for node in ast.walk(tree):
            if isinstance(node, ast.Import):
                for alias in node.names:
                    add(name, alias.name)
            elif isinstance(node, ast.ImportFrom):
                if node.level == 0:
                    base = node.module or ""
                else:
                    if node.level - 1 >= len(here):
                        raise AssertionError(f"{path}: {'.' * node.level}{node.module or ''} reaches above {package}")
                    top = here[: len(here) - (node.level - 1)]
                    base = ".".join(top + ([node.module] if node.module else []))
                # `from X import y`: the module X.y when y is one (`from . import fakes`),
                # else X's namespace, that is X itself (`from . import __version__`).
                for alias in node.names:
                    dotted = f"{base}.{alias.name}"
                    add(name, dotted if dotted in known else base)
    return graph


def cycles(graph: Dict[str, Set[str]], exempt: Set[Tuple[str, str]] = frozenset()) -> List[List[str]]:
    """The strongly connected groups of two or more modules (Tarjan), each sorted."""
    edges = {a: sorted(b for b in targets if (a, b) not in exempt) for a, targets in graph.items()}
    index: Dict[str, int] = {}
    low: Dict[str, int] = {}
    stack: List[str] = []
    on_stack: Set[str] = set()
    groups: List[List[str]] = []

    def visit(v: str) -> None:
        index[v] = low[v] = len(index)
        stack.append(v)
        on_stack.add(v)
        for w in edges.get(v, ()):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on_stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            group = []
            while True:
                w = stack.pop()
                on_stack.discard(w)
                group.append(w)
                if w == v:
                    break
            if len(group) > 1:
                groups.append(sorted(group))

    for v in sorted(edges):
        if v not in index:
            visit(v)
    return sorted(groups)


def describe(graph: Dict[str, Set[str]], group: List[str]) -> str:
    inside = set(group)
    lines = [f"  {a} -> {b}" for a in group for b in sorted(graph[a]) if b in inside]
    return "import cycle among " + ", ".join(group) + ":\n" + "\n".join(lines)


def package_folder() -> Path:
    import spheremap

    return Path(spheremap.__file__).resolve().parent


def test_the_package_imports_one_way():
    graph = import_graph(package_folder())
    assert len(graph) > 10 and graph[PACKAGE], "the graph did not find the package's modules"
    found = cycles(graph, EXEMPT)
    assert not found, "\n".join(describe(graph, g) for g in found)


def test_the_exempt_edges_are_real_edges_of_this_tree():
    graph = import_graph(package_folder())
    for a, b in EXEMPT:
        assert b in graph.get(a, ()), f"{a} no longer imports {b}: remove the exemption from EXEMPT"


def test_the_check_finds_a_cycle_through_a_function_level_import(tmp_path):
    pkg = tmp_path / "pkg"
    pkg.mkdir()
    (pkg / "__init__.py").write_text("from .a import f\n")
    (pkg / "a.py").write_text("from . import b\n\ndef f():\n    return b.g()\n")
    (pkg / "b.py").write_text("def g():\n    from .a import f  # deferred, still a dependency\n    return f\n")
    (pkg / "c.py").write_text("import pkg\nfrom .a import f\n")
    graph = import_graph(pkg, "pkg")
    assert graph == {"pkg": {"pkg.a"}, "pkg.a": {"pkg.b"}, "pkg.b": {"pkg.a"}, "pkg.c": {"pkg", "pkg.a"}}
    assert cycles(graph) == [["pkg.a", "pkg.b"]]
    assert cycles(graph, {("pkg.b", "pkg.a")}) == []
    (pkg / "a.py").write_text("import pkg.c\n")  # a -> c -> package -> a
    assert cycles(import_graph(pkg, "pkg")) == [["pkg", "pkg.a", "pkg.c"]]


#: What the modules split for one topic each defined before the split, and
#: where each name lives now (each stays importable from the old module).
MOVED = {
    "spheremap.scene": {
        "MAPPINGS": "spheremap.scene", "Scene": "spheremap.scene", "Material": "spheremap.render",
        "Mesh": "spheremap.mesh", "vertex_normals": "spheremap.mesh", "crease_normals": "spheremap.mesh",
        "Camera": "spheremap.camera", "Transform": "spheremap.camera", "look_at": "spheremap.camera",
        "frustum": "spheremap.camera", "ortho": "spheremap.camera",
    },
    "spheremap.builtin": {
        "SUN_DIRECTION": "spheremap.sky", "default_sky": "spheremap.sky", "default_sky_environment": "spheremap.sky",
        "default_environment": "spheremap.sky", "sphere_mesh": "spheremap.builtin", "torus_mesh": "spheremap.builtin",
        "knot_mesh": "spheremap.builtin", "default_scene": "spheremap.builtin",
    },
    "spheremap.fakes": {
        "normal_texcoords": "spheremap._fake_texcoords", "matcap_texcoords": "spheremap._fake_texcoords",
        "mapping_error": "spheremap.fakes",
    },
}


def test_the_split_modules_still_export_what_they_defined():
    import importlib
    import pickle

    for old, names in MOVED.items():
        module = importlib.import_module(old)
        for name, home in names.items():
            value = getattr(importlib.import_module(home), name)
            assert getattr(module, name) is value, f"{old}.{name} is not {home}.{name}"
    # Pickles made before the split name the classes by their old module.
    scene = importlib.import_module("spheremap.scene")
    mesh = scene.Mesh([[0, 0, 0], [1, 0, 0], [0, 1, 0]], None, [[0, 1, 2]])
    old_pickle = pickle.dumps(mesh, protocol=2).replace(b"spheremap.mesh", b"spheremap.scene")
    assert b"spheremap.scene" in old_pickle
    assert (pickle.loads(old_pickle).vertices == mesh.vertices).all()


if __name__ == "__main__":
    folder = Path(sys.argv[1]) if len(sys.argv) > 1 else package_folder()
    graph = import_graph(folder)
    found = cycles(graph)
    for group in found:
        print(describe(graph, group))
    print(f"{len(graph)} modules, {sum(map(len, graph.values()))} edges, {len(found)} cycles (no exemptions)")
    sys.exit(1 if found else 0)
