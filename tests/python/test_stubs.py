"""The type stubs describe exactly the extension's public surface, and every public name has a docstring."""

from __future__ import annotations

import ast
from pathlib import Path

import contactid._core as core

STUBS = Path(core.__file__).parent / "_core.pyi"
CLASSES = (
    core.Robot,
    core.Estimator,
    core.Estimate,
    core.Candidate,
    core.Simulator,
    core.SimulatedContact,
    core.MomentumObserver,
    core.Handler,
    core.NatureClassifier,
)


def stub_members() -> dict[str, set[str]]:
    tree = ast.parse(STUBS.read_text())
    members: dict[str, set[str]] = {"": set()}
    for node in tree.body:
        if isinstance(node, ast.ClassDef):
            members[node.name] = {
                n.name for n in node.body if isinstance(n, ast.FunctionDef) and not n.name.startswith("_")
            }
            members[""].add(node.name)
        elif isinstance(node, ast.AnnAssign) and isinstance(node.target, ast.Name):
            members[""].add(node.target.id)
        elif isinstance(node, ast.FunctionDef):
            members[""].add(node.name)
    return members


def test_stubs_match_the_extension():
    stubs = stub_members()
    runtime = {name for name in dir(core) if not name.startswith("_")} | {"__version__"}
    assert stubs[""] - {"__version__"} == runtime - {"__version__"}
    for cls in CLASSES:
        public = {name for name in dir(cls) if not name.startswith("_")}
        assert stubs[cls.__name__] == public, cls.__name__


def test_every_public_name_has_a_docstring():
    assert core.evaluate.__doc__
    for cls in CLASSES:
        assert cls.__doc__, cls.__name__
        missing = [
            name for name in dir(cls) if not name.startswith("_") and not (getattr(cls, name).__doc__ or "").strip()
        ]
        assert not missing, f"{cls.__name__}: {missing}"
