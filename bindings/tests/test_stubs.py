"""Every public name has a docstring and a type stub."""

from __future__ import annotations

import ast
import inspect
from pathlib import Path

import corral
import corral._corral as native


def stub_names() -> dict[str, set[str]]:
    """Top-level names in the shipped stub, and each class's members."""
    stub = Path(native.__file__).with_name("_corral.pyi")
    assert stub.exists(), "the wheel ships _corral.pyi"
    tree = ast.parse(stub.read_text())
    names: dict[str, set[str]] = {}
    for node in tree.body:
        if isinstance(node, (ast.FunctionDef, ast.ClassDef)):
            names[node.name] = set()
            if isinstance(node, ast.ClassDef):
                names[node.name] = {
                    n.name for n in node.body if isinstance(n, ast.FunctionDef)
                }
        elif isinstance(node, ast.AnnAssign) and isinstance(node.target, ast.Name):
            names[node.target.id] = set()
        elif isinstance(node, ast.Assign):
            names.update({t.id: set() for t in node.targets if isinstance(t, ast.Name)})
    return names


def test_native_names_have_stubs_and_docstrings() -> None:
    stubs = stub_names()
    assert (Path(corral.__file__).parent / "py.typed").exists()
    for name in dir(native):
        if name.startswith("__"):
            continue
        obj = getattr(native, name)
        assert name in stubs, f"{name} has no stub"
        if isinstance(obj, (int, str)):
            continue
        assert inspect.getdoc(obj), f"{name} has no docstring"
        if inspect.isclass(obj) and not issubclass(obj, BaseException):
            for member, value in vars(obj).items():
                if member.startswith("_"):
                    continue
                assert member in stubs[name], f"{name}.{member} has no stub"
                assert inspect.getdoc(value), f"{name}.{member} has no docstring"


def test_package_exports_and_environment_docs() -> None:
    for name in corral.__all__:
        assert inspect.getdoc(getattr(corral, name)) or isinstance(getattr(corral, name), int), name
    env = corral.ParallelEnv
    for member in ("reset", "step", "observation_space", "action_space", "state", "render", "close"):
        assert inspect.getdoc(getattr(env, member)), member
