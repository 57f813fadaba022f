"""The API reference's pages, written when the docs build.

Every public name of ``spheremap`` (its ``__all__``) gets a page of its
own, and every public submodule (found with pkgutil, so a new module is
never left out) gets a page with its notes and a table of its names: those
the package exports link to their pages, the rest are documented there.
"""

from __future__ import annotations

import importlib
import inspect
import pkgutil
from pathlib import Path
from types import ModuleType

import spheremap

HERE = Path(__file__).resolve().parent
OUT = HERE / "api" / "generated"


def public_modules() -> list[str]:
    names = []
    for info in pkgutil.iter_modules(spheremap.__path__, "spheremap."):
        leaf = info.name.rsplit(".", 1)[1]
        if not leaf.startswith("_"):
            names.append(info.name)
    return sorted(names)


def module_names(module: ModuleType) -> list[str]:
    declared = getattr(module, "__all__", None)
    if declared is not None:
        return list(declared)
    names = []
    for name, obj in vars(module).items():
        if name.startswith("_"):
            continue
        if (inspect.isfunction(obj) or inspect.isclass(obj)) and obj.__module__ == module.__name__:
            names.append(name)
    return sorted(names)


def _write(path: Path, text: str) -> None:
    # Rewritten only when changed, so an incremental build stays incremental.
    if not path.exists() or path.read_text() != text:
        path.write_text(text)


def _title(text: str, mark: str = "=") -> str:
    return f"{text}\n{mark * len(text)}\n"


def generate() -> None:
    OUT.mkdir(parents=True, exist_ok=True)
    top = list(spheremap.__all__)
    exported = {id(getattr(spheremap, n)) for n in top}
    lines = [_title("The spheremap namespace"), "", ".. currentmodule:: spheremap", "",
             "Everything below is importable from ``spheremap`` itself.", "",
             ".. autosummary::", "   :toctree: .", ""]
    lines += [f"   {n}" for n in top]
    _write(OUT / "spheremap.rst", "\n".join(lines) + "\n")
    modules = public_modules()
    for name in modules:
        module = importlib.import_module(name)
        names = module_names(module)
        # A module whose name is also a function's (spheremap.render) takes
        # no index entry of its own, so that the function keeps the name.
        clash = hasattr(spheremap, name.rsplit(".", 1)[1]) and not inspect.ismodule(
            getattr(spheremap, name.rsplit(".", 1)[1]))
        lines = [_title(f"``{name}``"), "", f".. automodule:: {name}", "   :no-members:"]
        if clash:
            lines.append("   :no-index:")
        lines.append("")
        shared = [n for n in names if id(getattr(module, n, None)) in exported]
        # A name another public module defines and lists is documented
        # there, once, and linked from here.
        elsewhere: dict[str, list[str]] = {}
        for n in names:
            home = getattr(getattr(module, n, None), "__module__", None)
            if (n not in shared and home != name and home in modules
                    and n in module_names(importlib.import_module(home))):
                elsewhere.setdefault(home, []).append(n)
        own = [n for n in names if n not in shared and not any(n in v for v in elsewhere.values())]
        if shared:
            lines += [_title("Exported by spheremap", "-"), "", ".. currentmodule:: spheremap", "",
                      ".. autosummary::", ""]
            lines += [f"   {n}" for n in names if n in shared and n in top]
            lines += [""]
        for home, listed in sorted(elsewhere.items()):
            lines += [_title(f"From {home}", "-"), "", f".. currentmodule:: {home}", "", ".. autosummary::", ""]
            lines += [f"   {n}" for n in listed] + [""]
        if own:
            lines += [_title(f"Only in {name}", "-"), "", f".. currentmodule:: {name}", "",
                      ".. autosummary::", "   :toctree: .", ""]
            lines += [f"   {n}" for n in own]
            lines += [""]
        _write(OUT / f"module.{name}.rst", "\n".join(lines) + "\n")
    lines = [".. toctree::", "   :maxdepth: 1", "", "   generated/spheremap"]
    lines += [f"   generated/module.{n}" for n in modules]
    _write(OUT / "toc.rst.inc", "\n".join(lines) + "\n")
