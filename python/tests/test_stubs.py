"""The typed stubs list exactly what the extension module has, methods included."""

from __future__ import annotations

import ast
import pathlib

import lfo._native as native

STUBS = pathlib.Path(native.__file__).parent / "_native.pyi"


def test_the_stubs_match_the_extension_module():
    tree = ast.parse(STUBS.read_text())
    stubbed = {}
    for node in tree.body:
        if isinstance(node, ast.FunctionDef):
            stubbed[node.name] = set()
        elif isinstance(node, ast.ClassDef):
            stubbed[node.name] = {n.name for n in node.body if isinstance(n, ast.FunctionDef) and not n.name.startswith("__")}
    public = {n for n in dir(native) if not n.startswith("__") and n not in ("_native",)}
    assert set(stubbed) == public
    for name, methods in stubbed.items():
        obj = getattr(native, name)
        if isinstance(obj, type):
            have = {m for m in vars(obj) if not m.startswith("__")}
            assert methods == have, name
