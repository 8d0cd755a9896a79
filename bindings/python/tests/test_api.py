"""The public API: what the package exports, its docstrings (help() shows parameters and units)
and the type stubs that describe it."""

import ast
import inspect
import pathlib

import hvdcflow

STUB = pathlib.Path(hvdcflow.__file__).with_name("__init__.pyi")


def test_exports():
    for name in hvdcflow.__all__:
        assert hasattr(hvdcflow, name), name


def test_every_public_callable_has_a_docstring():
    missing = []
    for name in hvdcflow.__all__:
        obj = getattr(hvdcflow, name)
        if not (obj.__doc__ or "").strip():
            missing.append(name)
        if inspect.isclass(obj) and not issubclass(obj, BaseException):
            for attr, member in vars(obj).items():
                if not attr.startswith("_") and not (getattr(member, "__doc__", "") or "").strip():
                    missing.append(f"{name}.{attr}")
    assert not missing, missing


def test_help_shows_parameters_and_units():
    doc = hvdcflow.Grid.solve.__doc__
    assert "tolerance_pu" in doc and "pu" in doc and "max_iterations" in doc
    sig = hvdcflow.Grid.solve.__text_signature__
    assert "tolerance_pu=1e-10" in sig and "solver='auto'" in sig.replace('"', "'")
    assert "p_mw" in hvdcflow.Grid.with_pfc.__doc__
    assert "'<element id>.<field>'" in hvdcflow.Prepared.solve.__doc__


def test_the_stub_describes_the_package():
    tree = ast.parse(STUB.read_text())
    names = {n.name for n in tree.body if isinstance(n, (ast.ClassDef, ast.FunctionDef))}
    assert set(hvdcflow.__all__) <= names
    methods = {
        n.name: {m.name for m in n.body if isinstance(m, ast.FunctionDef)}
        for n in tree.body if isinstance(n, ast.ClassDef)
    }
    for cls in ("Grid", "PowerFlow", "Prepared"):
        real = {a for a in dir(getattr(hvdcflow, cls)) if not a.startswith("_")}
        assert real <= methods[cls], (cls, real - methods[cls])
    assert (STUB.parent / "py.typed").exists()
