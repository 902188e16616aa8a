"""The hand-written stubs of ``herd._herd`` name exactly what the compiled module has."""

from __future__ import annotations

import ast
import pathlib

import herd
from herd import _herd

STUBS = pathlib.Path(herd.__file__).with_name("_herd.pyi")


def _stub_names() -> dict[str, set[str]]:
    tree = ast.parse(STUBS.read_text())
    names: dict[str, set[str]] = {"": set()}
    for node in tree.body:
        if isinstance(node, ast.ClassDef):
            names[""].add(node.name)
            names[node.name] = {n.name for n in node.body if isinstance(n, ast.FunctionDef) and n.name != "__init__"}
        elif isinstance(node, ast.FunctionDef):
            names[""].add(node.name)
        elif isinstance(node, ast.AnnAssign) and isinstance(node.target, ast.Name):
            names[""].add(node.target.id)
    return names


def test_the_stubs_match_the_compiled_module():
    stubs = _stub_names()
    public = {n for n in dir(_herd) if not n.startswith("_")} | {"__version__"}
    assert stubs[""] == public
    for cls in ("Worlds", "Policy"):
        have = {n for n in dir(getattr(_herd, cls)) if not n.startswith("_")}
        assert stubs[cls] == have, cls
    assert (STUBS.parent / "py.typed").exists()
