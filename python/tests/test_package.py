"""The installed package is the one built from this checkout."""

import tirefriction


def test_version_matches_the_rust_crate():
    import pathlib
    import re

    cargo = pathlib.Path(__file__).resolve().parents[2] / "Cargo.toml"
    m = re.search(r'^\[workspace\.package\][^\[]*?^version = "([^"]+)"', cargo.read_text(), re.M | re.S)
    assert m is not None
    assert tirefriction.__version__ == m.group(1)


def test_all_names_exist_and_the_stub_matches_the_extension():
    import ast
    import pathlib

    from tirefriction import _tirefriction

    for name in tirefriction.__all__:
        assert hasattr(tirefriction, name), name
    stub = pathlib.Path(tirefriction.__file__).with_name("_tirefriction.pyi")
    tree = ast.parse(stub.read_text())
    declared = set()
    for node in tree.body:
        if isinstance(node, (ast.FunctionDef, ast.ClassDef)):
            declared.add(node.name)
        elif isinstance(node, ast.AnnAssign) and isinstance(node.target, ast.Name):
            declared.add(node.target.id)
    public = {n for n in dir(_tirefriction) if not n.startswith("_")} | {"__version__"}
    declared.discard("_F64")
    assert {n for n in declared if not n.startswith("_")} | {"__version__"} == public
    assert (stub.parent / "py.typed").is_file()


def test_public_callables_have_docstrings():
    for name in tirefriction.__all__:
        obj = getattr(tirefriction, name)
        if callable(obj):
            assert obj.__doc__ and len(obj.__doc__) > 20, name


def test_ipc_is_imported_lazily():
    import importlib.util

    if importlib.util.find_spec("iceoryx2") is None:
        return
    assert tirefriction.ipc.__name__ == "tirefriction.ipc"
