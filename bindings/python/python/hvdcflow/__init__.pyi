"""Type stubs of hvdcflow: the parameters, their units and what each call returns."""

from os import PathLike
from typing import Any, Dict, List, Literal, Mapping, Optional, Sequence, Tuple, Union

import pandas as pd

__version__: str

Solver = Literal["auto", "dense", "sparse"]
StrPath = Union[str, PathLike]

class HvdcflowError(Exception):
    """Base class of every error hvdcflow raises."""

    message: str

class CaseError(HvdcflowError):
    """A case (TOML, CSV folder or MATACDC file) could not be read or is invalid."""

    file: Optional[str]
    line: Optional[int]
    """1-based line in the file, when the error is in one."""
    element: Optional[str]
    """The element at fault, e.g. 'line "A1-C2"'."""
    id: Optional[str]
    key: Optional[str]
    """The case-file key at fault (an unknown, missing or invalid key)."""

class ValidationError(HvdcflowError):
    """A grid is not a valid power-flow problem (after an edit such as Grid.with_pfc)."""

    element: Optional[str]
    """'bus', 'line', 'pfc', 'dcdc' or None."""
    id: Optional[str]
    field: Optional[str]

class SolveError(HvdcflowError):
    """A valid case could not be solved."""

    kind: str
    """'not_converged', 'diverged', 'singular_jacobian', 'target_out_of_reach', 'cannot_hold',
    'ill_conditioned', 'non_finite_result', 'dcdc_out_of_reach', 'rating_exceeded',
    'beyond_loadability'."""
    iterations: Optional[int]
    mismatch_history_pu: List[float]
    """Largest mismatch at each iterate, pu, from the initial guess."""
    worst_equation: Optional[str]
    last_iterate: Optional[Dict[str, Dict[str, float]]]
    """{'buses': {id: v_pu}, 'pfcs': {id: n_h}} at the last iterate."""

class NotConvergedError(SolveError):
    """Newton-Raphson reached max_iterations before the mismatch fell below tolerance_pu."""

class ProfileError(HvdcflowError):
    """A time-series profile or a set-point mapping is invalid."""

    file: str
    line: Optional[int]
    column: Optional[str]
    value: Optional[str]

class SetPointError(HvdcflowError):
    """A set-point cannot be applied to a prepared grid."""

    element: Optional[str]

class PowerFlow:
    """A solved power flow. Tables are DataFrames indexed by element id (islands by island,
    violations by row) whose columns are the CLI's CSV columns, same names and units."""

    @property
    def case(self) -> str: ...
    @property
    def converged(self) -> bool: ...
    @property
    def iterations(self) -> int: ...
    @property
    def max_mismatch_pu(self) -> float: ...
    @property
    def mismatch_history_pu(self) -> List[float]: ...
    @property
    def losses_mw(self) -> float:
        """Line losses (series and shunt), MW."""
    @property
    def losses_pu(self) -> float: ...
    @property
    def shunt_losses_mw(self) -> float: ...
    @property
    def buses(self) -> pd.DataFrame:
        """type, v_pu, v_kv, p_pu, p_mw (net injection, + = generation), island, in_service."""
    @property
    def lines(self) -> pd.DataFrame:
        """from, to, p_from_pu, p_to_pu, p_from_mw, p_to_mw (from that end into the line),
        loss_pu, loss_mw, i_ka, loading_percent, in_service."""
    @property
    def pfcs(self) -> pd.DataFrame:
        """mode, input, output, n_h, dv_kv, p_pu, p_mw (output -> input), converter_mw, line, at,
        p_target_pu, p_line_pu, i_target_ka, i_line_ka, target_met, at_limit, in_service."""
    @property
    def dcdcs(self) -> pd.DataFrame:
        """mode, input, output, ratio, v_in_kv, v_out_kv, p_mw, p_set_mw, loading_percent,
        target_met, at_limit, in_service."""
    @property
    def islands(self) -> pd.DataFrame:
        """buses, base_voltage_kv, losses_mw, slack_p_mw, dcdc_in_mw, reference, droop_p_mw."""
    @property
    def violations(self) -> pd.DataFrame:
        """element, id, quantity, value, limit."""
    def to_json(self) -> str:
        """The CLI's JSON document (solve --format json)."""
    def to_dict(self) -> Dict[str, Any]:
        """The CLI's JSON document as a dict."""
    def to_text(self) -> str:
        """The CLI's text tables."""
    def value(self, table: Literal["buses", "lines", "pfcs", "dcdcs"], id: str, key: str) -> Any:
        """One value without building a DataFrame, e.g. pf.value('pfcs', 'SPDC-1', 'n_h')."""

class Prepared:
    """A grid prepared for many solves (factorization analysis reused, warm starts)."""

    @property
    def grid(self) -> Grid: ...
    def solve(self, set_points: Optional[Mapping[str, float]] = None, **kwargs: float) -> PowerFlow:
        """Applies set-points ('<element id>.<field>' keys, the profile's columns, e.g.
        {'SPDC-1.p_target_mw': 200}) and solves, warm-started. Raises SetPointError, ProfileError
        (unknown key) or SolveError."""
    def reset_start(self) -> None:
        """The next solve starts flat."""

class Grid:
    """A validated grid; immutable (the with_* methods return new grids)."""

    @property
    def name(self) -> str: ...
    @property
    def base_power_mw(self) -> float: ...
    @property
    def base_voltage_kv(self) -> float: ...
    @property
    def configuration(self) -> str: ...
    @property
    def bus_ids(self) -> List[str]: ...
    @property
    def line_ids(self) -> List[str]: ...
    @property
    def pfc_ids(self) -> List[str]: ...
    @property
    def dcdc_ids(self) -> List[str]: ...
    def to_toml(self) -> str: ...
    def export_matacdc(self, pfc: Literal["refuse", "blocked"] = "refuse") -> str: ...
    def solve(
        self,
        *,
        tolerance_pu: float = 1e-10,
        max_iterations: int = 20,
        strict_limits: bool = False,
        solver: Solver = "auto",
    ) -> PowerFlow:
        """Solves the power flow; raises SolveError / NotConvergedError."""
    def with_pfc(
        self,
        id: str,
        *,
        blocked: bool = False,
        n_h: Optional[float] = None,
        p_pu: Optional[float] = None,
        p_mw: Optional[float] = None,
        i_ka: Optional[float] = None,
    ) -> Grid:
        """This grid with one PFC's mode replaced (exactly one keyword)."""
    def with_bus(
        self,
        id: str,
        *,
        p_mw: Optional[float] = None,
        p_pu: Optional[float] = None,
        v_pu: Optional[float] = None,
        p_set_mw: Optional[float] = None,
        p_set_pu: Optional[float] = None,
        v_set_pu: Optional[float] = None,
        in_service: Optional[bool] = None,
    ) -> Grid:
        """This grid with one bus's set-points changed."""
    def with_out_of_service(self, ids: Sequence[str]) -> Grid:
        """This grid with these elements (any kind, by id) out of service."""
    def prepare(
        self,
        *,
        tolerance_pu: float = 1e-10,
        max_iterations: int = 20,
        strict_limits: bool = False,
        solver: Solver = "auto",
    ) -> Prepared: ...
    def sweep(
        self,
        pfc: str,
        start: float,
        stop: float,
        steps: int,
        *,
        quantity: Literal["p_pu", "p_mw", "i_ka", "n_h"] = "p_pu",
        progress: bool = False,
        tolerance_pu: float = 1e-10,
        max_iterations: int = 20,
        strict_limits: bool = False,
        solver: Solver = "auto",
    ) -> pd.DataFrame:
        """The CLI's sweep --format csv as a DataFrame."""
    def place(
        self,
        *,
        shift_mw: float = 50.0,
        lines: Optional[Sequence[str]] = None,
        progress: bool = False,
        tolerance_pu: float = 1e-10,
        max_iterations: int = 20,
        strict_limits: bool = False,
        solver: Solver = "auto",
    ) -> pd.DataFrame:
        """The CLI's place --format csv as a DataFrame."""
    def contingency(
        self,
        *,
        converters: bool = False,
        dcdc_fallback: Literal["keep-ratio", "none"] = "keep-ratio",
        progress: bool = False,
        tolerance_pu: float = 1e-10,
        max_iterations: int = 20,
        strict_limits: bool = False,
        solver: Solver = "auto",
    ) -> pd.DataFrame:
        """The CLI's contingency --format csv as a DataFrame."""
    def timeseries(
        self,
        profile: Union[pd.DataFrame, StrPath],
        *,
        steps: Optional[Tuple[int, int]] = None,
        progress: bool = False,
        parallel: bool = True,
        warm_start: bool = True,
        tolerance_pu: float = 1e-10,
        max_iterations: int = 20,
        strict_limits: bool = False,
        solver: Solver = "auto",
    ) -> pd.DataFrame:
        """One power flow per profile row, in parallel without the GIL; the CLI's output columns."""

def load_case(path: StrPath) -> Grid:
    """Reads a TOML case file or a folder of CSV tables; raises CaseError."""

def parse_case(text: str, name: str = "<string>") -> Grid:
    """Parses a TOML case from text; raises CaseError."""

def generate(n: int, *, seed: int = 1, pfcs: int = 0) -> Grid:
    """A realistic meshed test grid of n buses with `pfcs` power-mode PFCs."""

def import_matacdc(path: StrPath, *, converter_losses: bool = False) -> Grid:
    """Imports a MATACDC 1.0 DC case; mapping notes are issued as UserWarning."""

def from_pandapower(net: Any, *, name: Optional[str] = None) -> Grid:
    """The DC part of a pandapower 3 net as a grid (see the module hvdcflow.pandapower)."""
