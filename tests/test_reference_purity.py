"""The oracle shares no code with what it checks: ``spheremap.reference``
imports nothing compiled, directly or through another module.

Two checks, as ``test_imports.py`` holds the import graph acyclic:

* statically, the import graph read from the sources (``ast``: every import
  wherever it stands, deferred ones inside functions included) is walked
  from ``spheremap.reference``; it must reach neither ``spheremap._core``
  nor any module that imports it (that module's code could call a kernel);
* dynamically, a fresh interpreter blocks ``spheremap._core`` (a meta path
  finder that raises ImportError for it) and runs reference computations:
  the kernels' oracle, the numpy sky and every environment conversion.

The one import the static walk leaves out is the implicit one of the parent
package: importing ``spheremap.reference`` first runs ``spheremap/__init__.py``,
which imports the compiled core to build the public API. That is the
package's namespace, not code of the oracle, so the dynamic check gives the
interpreter a bare ``spheremap`` package (its ``__path__`` only, no
``__init__`` run) and imports the reference's real files through it. The
other way, making ``spheremap/__init__`` tolerate a missing core, would
change what a broken install reports to every user to suit a test.
"""

import subprocess
import sys
import textwrap
from pathlib import Path
from typing import Dict, List, Set

from test_imports import import_graph, package_folder

REFERENCE = "spheremap.reference"
CORE = "spheremap._core"


def reachable(graph: Dict[str, Set[str]], start: str) -> Dict[str, List[str]]:
    """Every module reachable from ``start`` with one path that reaches it."""
    paths = {start: [start]}
    todo = [start]
    while todo:
        here = todo.pop()
        for there in sorted(graph.get(here, ())):
            if there not in paths:
                paths[there] = paths[here] + [there]
                todo.append(there)
    return paths


def compiled_reach(graph: Dict[str, Set[str]], start: str) -> List[str]:
    """Import chains from ``start`` (or a module inside it) to the compiled core,
    one for each module on the way that imports the core."""
    found: Dict[str, str] = {}
    for module in sorted(m for m in graph if m == start or m.startswith(start + ".")):
        for name, path in reachable(graph, module).items():
            if CORE in graph.get(name, ()) and name not in found:
                found[name] = " -> ".join(path + [CORE])
    return sorted(found.values())


def test_the_reference_reaches_nothing_compiled_in_the_import_graph():
    graph = import_graph(package_folder())
    assert REFERENCE in graph and f"{REFERENCE}._resampler" in graph, "the graph does not see the reference package"
    assert CORE in graph, "the graph does not see the compiled core (its stub _core.pyi)"
    assert CORE in graph["spheremap.texgen"], "the graph misses texgen's import of the core"
    chains = compiled_reach(graph, REFERENCE)
    assert not chains, "the oracle reaches compiled code:\n  " + "\n  ".join(chains)


def test_the_static_check_finds_a_hidden_path_to_the_core(tmp_path):
    # A subpackage module whose deferred import of a sibling module leads to
    # the compiled module: the walk must report it, and a clean tree must pass.
    pkg = tmp_path / "spheremap"
    (pkg / "reference").mkdir(parents=True)
    (pkg / "__init__.py").write_text("from . import _core, texgen\n")
    (pkg / "_core.pyi").write_text("def f() -> None: ...\n")
    (pkg / "texgen.py").write_text("from ._core import f\n")
    (pkg / "_arrays.py").write_text("import math\n")
    (pkg / "reference" / "__init__.py").write_text("from ._kernels import g\n")
    (pkg / "reference" / "_kernels.py").write_text("from .. import _arrays\n\ndef g():\n    return _arrays\n")
    assert compiled_reach(import_graph(pkg), REFERENCE) == []
    (pkg / "reference" / "_kernels.py").write_text("def g():\n    from ..texgen import f\n    return f\n")
    assert compiled_reach(import_graph(pkg), REFERENCE) == [
        "spheremap.reference -> spheremap.reference._kernels -> spheremap.texgen -> spheremap._core",
    ]


BLOCKED_RUN = textwrap.dedent(
    """
    import importlib.abc, importlib.machinery, sys, types

    class Blocked(importlib.abc.MetaPathFinder):
        def find_spec(self, name, path=None, target=None):
            if name == "spheremap._core":
                raise ImportError("spheremap._core is blocked: the oracle must not need it")
            return None

    sys.meta_path.insert(0, Blocked())
    # The package's namespace only: its __init__ (the public API, over the core) is not run.
    package = types.ModuleType("spheremap")
    package.__path__ = [sys.argv[1]]
    package.__spec__ = importlib.machinery.ModuleSpec("spheremap", None, is_package=True)
    package.__spec__.submodule_search_locations = package.__path__
    sys.modules["spheremap"] = package
    try:
        import spheremap._core
    except ImportError:
        pass
    else:
        raise SystemExit("the block did not block")

    import numpy as np
    import spheremap.reference as ref
    # Environments as the reference reads them, by duck typing (kind, and the
    # source's image, faces, eye frame or function): spheremap.envmap itself
    # needs the core (its argument checks read the core's names and limits).
    from types import SimpleNamespace as ns

    class Environment:
        def __init__(self, kind, **source):
            self.kind, self._source = kind, ns(**source)

    def image(a):
        return ns(image=np.asarray(a, np.float32))

    p = np.array([[0.0, 0.0, -5.0], [1.0, 2.0, -3.0]])
    n = np.array([[0.0, 0.0, 1.0], [1.0, 0.0, 0.0]])
    st = ref.sphere_texcoords(p, n)
    assert np.allclose(st[0], 0.5) and np.isfinite(st).all()
    assert np.allclose(ref.sphere_texcoords(p, n, np.eye(4)), st)
    assert ref.sphere_directions(st).shape == (2, 3)
    assert np.allclose(ref.default_sky([[0.0, 1.0, 0.0]]), [[0.16, 0.33, 0.72]], atol=0.01)  # the zenith

    pano = np.random.default_rng(1).random((16, 32, 3)).astype(np.float32)
    views = {
        "function": Environment("function", fn=lambda d: 0.5 + 0.5 * d, channels=3),
        "equirect": Environment("equirect", pyramid=image(pano)),
        "cube": Environment("cube", pyramids=[image(f) for f in np.random.default_rng(2).random((6, 8, 8, 3))]),
    }
    sphere = ref.environment_sphere_map(views["equirect"], 16, samples=2)
    views["sphere map"] = Environment("sphere map", pyramid=image(sphere), rotation=np.eye(3))
    for kind, env in views.items():
        assert ref.environment_sphere_map(env, 12, samples=2).shape == (12, 12, 3), kind
        assert ref.environment_equirect(env, 16, samples=1).shape == (8, 16, 3), kind
        assert ref.environment_cube(env, 4, samples=1).shape == (6, 4, 4, 3), kind
        d = np.array([[0.0, 1.0, 0.0], [0.6, 0.0, -0.8]])
        assert ref.environment_read(env, d, 0.1).shape == (2, 3), kind
    loaded = sorted(m for m in sys.modules if m == "spheremap" or m.startswith("spheremap."))
    assert "spheremap._core" not in loaded, loaded
    compiled = [m for m in loaded if not (getattr(sys.modules[m], "__file__", None) or ".py").endswith(".py")]
    assert not compiled, compiled
    print(" ".join(loaded))
    """
)


def test_the_reference_computes_with_the_compiled_core_blocked():
    folder = package_folder()
    done = subprocess.run(
        [sys.executable, "-c", BLOCKED_RUN, str(folder)], capture_output=True, text=True, timeout=300
    )
    assert done.returncode == 0, done.stderr[-3000:]
    loaded = set(done.stdout.split())
    assert {"spheremap.reference", "spheremap.reference._resampler", "spheremap.reference._sky"} <= loaded, loaded


def test_the_block_catches_an_oracle_that_needs_the_core(tmp_path):
    # The same run over a copy of the package whose reference calls the
    # compiled texgen (as it did before this test) must fail.
    import shutil

    copy = tmp_path / "spheremap"
    shutil.copytree(package_folder(), copy, ignore=shutil.ignore_patterns("*.so", "*.pyd", "__pycache__"))
    sources = copy / "reference" / "_sources.py"
    text = sources.read_text()
    assert "from ._kernels import sphere_texcoords" in text
    sources.write_text(text.replace("from ._kernels import sphere_texcoords", "from ..texgen import sphere_texcoords"))
    done = subprocess.run([sys.executable, "-c", BLOCKED_RUN, str(copy)], capture_output=True, text=True, timeout=300)
    assert done.returncode != 0 and "spheremap._core is blocked" in done.stderr, done.stderr[-3000:]
    assert compiled_reach(import_graph(copy), REFERENCE), "the static walk missed the same path"


def test_the_oracles_sky_has_the_packages_sun():
    # Written out twice on purpose (the oracle shares no code), so held equal here.
    from spheremap import SUN_DIRECTION, reference, sky

    assert reference._sky.SUN_DIRECTION == SUN_DIRECTION
    assert reference._sky.SUN_SIGMA == sky._SUN_SIGMA
