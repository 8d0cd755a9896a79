"""hvdcflow: static power flow of multi-terminal HVDC grids with series DC power flow controllers
(SPDC-PFC) in the Newton-Raphson Jacobian, from Python.

The package is a thin layer over the Rust crate of the same name: every power flow, study and file
format is the crate's; results come as pandas DataFrames whose columns are the command line's CSV
columns (same names, same units: ``_pu``, ``_mw``, ``_kv``, ``_ka``, ``_percent``).

>>> import hvdcflow
>>> pf = hvdcflow.load_case("data/cigre_dcs3.toml").solve()
>>> round(pf.pfcs.loc["SPDC-1", "n_h"], 7)
-0.0019749
"""

from ._native import (
    CaseError,
    Grid,
    HvdcflowError,
    NotConvergedError,
    PowerFlow,
    Prepared,
    ProfileError,
    SetPointError,
    SolveError,
    ValidationError,
    generate,
    import_matacdc,
    load_case,
    parse_case,
)
from .pandapower import from_pandapower

__version__ = "0.1.0"

__all__ = [
    "CaseError",
    "Grid",
    "HvdcflowError",
    "NotConvergedError",
    "PowerFlow",
    "Prepared",
    "ProfileError",
    "SetPointError",
    "SolveError",
    "ValidationError",
    "from_pandapower",
    "generate",
    "import_matacdc",
    "load_case",
    "parse_case",
]
