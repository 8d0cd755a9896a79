//! `hvdcflow._native`: the Python extension module of hvdcflow (PyO3, abi3).
//!
//! The bindings only translate: every power flow, study and file format is the `hvdcflow` crate's
//! public API. This module turns Python arguments into the crate's types, the crate's results into
//! Python values (the tables as columns of plain values, which `hvdcflow._frames` makes into pandas
//! DataFrames), and the crate's typed errors into exceptions with fields. The heavy work (solves,
//! studies, the time series) runs with the GIL released.
#![deny(missing_docs)]

use std::collections::HashMap;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use hvdcflow::io::profile::Target;
use hvdcflow::render::columns::{Column, Value};
use hvdcflow::render::report::{BUSES, DCDCS, ISLANDS, LINES, PFCS, VIOLATIONS};
use hvdcflow::solution::SolveFailure;
use hvdcflow::studies::contingency::contingency_with_progress;
use hvdcflow::studies::place::place_with_progress;
use hvdcflow::studies::sweep::sweep_with_progress;
use hvdcflow::studies::DcdcFallback;
use hvdcflow::{
    BusKind, CaseError as RsCaseError, ContingencyOptions, ExportOptions, GenerateOptions, ImportOptions,
    MatacdcError, PfcExport, PfcOverride, PfcSetting, PlaceOptions, Profile, ProfileError as RsProfileError,
    SetPointError as RsSetPointError, SolveError as RsSolveError, SolveOptions, SolverKind, SweepQuantity,
    SweepSpec, TimeSeriesOptions, ValidationError as RsValidationError,
};
use pyo3::create_exception;
use pyo3::exceptions::{PyException, PyKeyError, PyTypeError, PyValueError};
use pyo3::prelude::*;
use pyo3::sync::PyOnceLock;
use pyo3::types::{PyBytes, PyDict, PyList};
use pyo3::IntoPyObjectExt;

create_exception!(
    _native,
    HvdcflowError,
    PyException,
    "Base class of every error hvdcflow raises."
);
create_exception!(
    _native,
    CaseError,
    HvdcflowError,
    "A case (TOML, CSV folder or MATACDC file) could not be read or is invalid. Fields: file, line (1-based or None), element (e.g. 'line \"A1-C2\"' or None), id, key (the case-file key at fault or None), message."
);
create_exception!(
    _native,
    ValidationError,
    HvdcflowError,
    "A grid is not a valid power-flow problem (after an edit such as with_pfc). Fields: element ('bus', 'line', 'pfc', 'dcdc' or None), id (the element's id or None), field (the case-file key or None), message."
);
create_exception!(
    _native,
    SolveError,
    HvdcflowError,
    "A valid case could not be solved. Fields: kind (e.g. 'not_converged', 'diverged', 'singular_jacobian', 'target_out_of_reach'), iterations, mismatch_history_pu (largest mismatch per iterate, pu, from the initial guess), worst_equation, last_iterate ({'buses': {id: v_pu}, 'pfcs': {id: n_h}}), message."
);
create_exception!(
    _native,
    NotConvergedError,
    SolveError,
    "Newton-Raphson reached max_iterations before the mismatch fell below tolerance_pu (a SolveError)."
);
create_exception!(
    _native,
    ProfileError,
    HvdcflowError,
    "A time-series profile or a set-point mapping is invalid. Fields: file, line, column, value, message."
);
create_exception!(
    _native,
    SetPointError,
    HvdcflowError,
    "A set-point cannot be applied to a prepared grid (wrong mode, out of bounds). Fields: element, message."
);

/// An exception of class `T` with `message` and the attributes `fields`.
fn raise<T: pyo3::type_object::PyTypeInfo>(
    py: Python<'_>,
    message: String,
    fields: Vec<(&str, Py<PyAny>)>,
) -> PyErr {
    let err = PyErr::new::<T, _>(message.clone());
    let value = err.value(py);
    let _ = value.setattr("message", message);
    for (k, v) in fields {
        let _ = value.setattr(k, v);
    }
    err
}

/// A Python value of `x` (infallible conversions only).
fn obj<'py, T: IntoPyObjectExt<'py>>(py: Python<'py>, x: T) -> Py<PyAny> {
    x.into_py_any(py).unwrap_or_else(|_| py.None())
}

/// (element kind, id, field) of a validation error, where it names them.
fn validation_fields(e: &RsValidationError) -> (Option<String>, Option<String>, Option<&'static str>) {
    use RsValidationError as V;
    let k = |kind: &hvdcflow::ElementKind| Some(kind.to_string());
    match e {
        V::DuplicateId { kind, id }
        | V::EmptyId { kind, id, .. }
        | V::ControlCharacterInId { kind, id }
        | V::SelfLoop { kind, id, .. }
        | V::VoltageLevels { kind, id, .. } => (k(kind), Some(id.clone()), None),
        V::EmptyReference { kind, id, field, .. }
        | V::UnknownBus { kind, id, field, .. }
        | V::BadValue { kind, id, field, .. }
        | V::MissingField { kind, id, field, .. }
        | V::Conflict { kind, id, field, .. }
        | V::BadKeyword { kind, id, field, .. } => (k(kind), Some(id.clone()), Some(field)),
        V::UnknownLine { pfc, .. } | V::UncontrollableLine { pfc, .. } => {
            (Some("pfc".into()), Some(pfc.clone()), Some("line"))
        }
        V::ControlEndNotOnLine { pfc, .. } => (Some("pfc".into()), Some(pfc.clone()), Some("at")),
        V::LineControlledTwice { b, .. } => (Some("pfc".into()), Some(b.clone()), Some("line")),
        V::PfcLoop { kind, pfc } | V::SlacksTiedByPfc { kind, pfc, .. } => (k(kind), Some(pfc.clone()), None),
        V::UnknownPfc { id } => (Some("pfc".into()), Some(id.clone()), None),
        V::NotAPfc { id } => (Some("dcdc".into()), Some(id.clone()), None),
        _ => (None, None, None),
    }
}

/// `ValidationError(element, id, field)`.
fn validation_err(py: Python<'_>, e: &RsValidationError) -> PyErr {
    let (element, id, field) = validation_fields(e);
    raise::<ValidationError>(
        py,
        e.to_string(),
        vec![
            ("element", obj(py, element)),
            ("id", obj(py, id)),
            ("field", obj(py, field)),
        ],
    )
}

/// The key a TOML syntax message names (``unknown field `x` ``, ``missing field `x` ``).
fn key_in_message(message: &str) -> Option<String> {
    for marker in ["field `", "key `"] {
        if let Some(k) = message.find(marker) {
            let rest = &message[k + marker.len()..];
            if let Some(end) = rest.find('`') {
                return Some(rest[..end].to_string());
            }
        }
    }
    None
}

/// `CaseError(file, line, element, id, key)`.
fn case_err(py: Python<'_>, e: &RsCaseError) -> PyErr {
    let (file, line, element, id, key) = match e {
        RsCaseError::Io { path, .. } | RsCaseError::TooLarge { path, .. } => {
            (Some(path.display().to_string()), None, None, None, None)
        }
        RsCaseError::Encoding { file, line, .. } => (Some(file.clone()), Some(*line), None, None, None),
        RsCaseError::Syntax {
            file,
            line,
            element,
            message,
        } => (
            Some(file.clone()),
            *line,
            element.clone(),
            None,
            key_in_message(message),
        ),
        RsCaseError::Invalid { file, source } => {
            let (kind, id, field) = validation_fields(source);
            let element = match (&kind, &id) {
                (Some(k), Some(i)) => Some(format!("{k} \"{i}\"")),
                _ => None,
            };
            (Some(file.clone()), None, element, id, field.map(str::to_string))
        }
        _ => (None, None, None, None, None),
    };
    raise::<CaseError>(
        py,
        e.to_string(),
        vec![
            ("file", obj(py, file)),
            ("line", obj(py, line)),
            ("element", obj(py, element)),
            ("id", obj(py, id)),
            ("key", obj(py, key)),
        ],
    )
}

/// `CaseError` of a MATACDC file (file and line where the error has them).
fn matacdc_err(py: Python<'_>, e: &MatacdcError) -> PyErr {
    let (file, line) = match e {
        MatacdcError::Io { path, .. } | MatacdcError::TooLarge { path, .. } => {
            (Some(path.display().to_string()), None)
        }
        MatacdcError::Encoding { file, line, .. }
        | MatacdcError::Syntax { file, line, .. }
        | MatacdcError::TooFewColumns { file, line, .. }
        | MatacdcError::BadValue { file, line, .. } => (Some(file.clone()), Some(*line)),
        MatacdcError::Missing { file, .. } => (Some(file.clone()), None),
        _ => (None, None),
    };
    raise::<CaseError>(
        py,
        e.to_string(),
        vec![
            ("file", obj(py, file)),
            ("line", obj(py, line)),
            ("element", py.None()),
            ("id", py.None()),
            ("key", py.None()),
        ],
    )
}

/// The snake-case name of a solve error's variant.
fn solve_kind(e: &RsSolveError) -> &'static str {
    match e {
        RsSolveError::NotConverged { .. } => "not_converged",
        RsSolveError::Diverged { .. } => "diverged",
        RsSolveError::SingularJacobian { .. } => "singular_jacobian",
        RsSolveError::TargetOutOfReach { .. } => "target_out_of_reach",
        RsSolveError::CannotHold { .. } => "cannot_hold",
        RsSolveError::IllConditioned { .. } => "ill_conditioned",
        RsSolveError::NonFiniteResult { .. } => "non_finite_result",
        RsSolveError::DcdcOutOfReach { .. } => "dcdc_out_of_reach",
        RsSolveError::RatingExceeded { .. } => "rating_exceeded",
        RsSolveError::BeyondLoadability { .. } => "beyond_loadability",
        _ => "other",
    }
}

/// `SolveError` / `NotConvergedError` of a failed solve, with its iterations, mismatch history,
/// worst equation and last iterate.
fn failure_err(py: Python<'_>, f: &SolveFailure) -> PyErr {
    let buses = PyDict::new(py);
    for b in &f.last_iterate_buses {
        let _ = buses.set_item(&b.id, b.v_pu);
    }
    let pfcs = PyDict::new(py);
    for p in &f.last_iterate_pfcs {
        let _ = pfcs.set_item(&p.id, p.n_h);
    }
    let last = PyDict::new(py);
    let _ = last.set_item("buses", buses);
    let _ = last.set_item("pfcs", pfcs);
    let fields = vec![
        ("kind", obj(py, solve_kind(&f.error))),
        ("iterations", obj(py, f.iterations)),
        ("mismatch_history_pu", obj(py, f.mismatch_history_pu.clone())),
        ("worst_equation", obj(py, f.worst_equation.clone())),
        ("last_iterate", last.into_any().unbind()),
    ];
    if matches!(f.error, RsSolveError::NotConverged { .. }) {
        raise::<NotConvergedError>(py, f.message.clone(), fields)
    } else {
        raise::<SolveError>(py, f.message.clone(), fields)
    }
}

/// `SolveError` of a typed error alone (no iterate kept).
fn solve_err(py: Python<'_>, e: &RsSolveError) -> PyErr {
    let iterations = match e {
        RsSolveError::NotConverged { iterations, .. }
        | RsSolveError::TargetOutOfReach { iterations, .. }
        | RsSolveError::DcdcOutOfReach { iterations, .. }
        | RsSolveError::IllConditioned { iterations, .. } => Some(*iterations),
        RsSolveError::Diverged { iteration, .. } | RsSolveError::SingularJacobian { iteration, .. } => {
            Some(*iteration)
        }
        _ => None,
    };
    let fields = vec![
        ("kind", obj(py, solve_kind(e))),
        ("iterations", obj(py, iterations)),
        ("mismatch_history_pu", obj(py, Vec::<f64>::new())),
        ("worst_equation", py.None()),
        ("last_iterate", py.None()),
    ];
    if matches!(e, RsSolveError::NotConverged { .. }) {
        raise::<NotConvergedError>(py, e.to_string(), fields)
    } else {
        raise::<SolveError>(py, e.to_string(), fields)
    }
}

/// `ProfileError(file, line, column, value)`.
fn profile_err(py: Python<'_>, e: &RsProfileError) -> PyErr {
    raise::<ProfileError>(
        py,
        e.to_string(),
        vec![
            ("file", obj(py, e.file.clone())),
            ("line", obj(py, e.line)),
            ("column", obj(py, e.column.clone())),
            ("value", obj(py, e.value.clone())),
        ],
    )
}

/// Solver options from the keyword arguments every solve takes.
fn solve_options(
    tolerance_pu: f64,
    max_iterations: usize,
    strict_limits: bool,
    solver: &str,
) -> PyResult<SolveOptions> {
    if !(1e-14..=1e-3).contains(&tolerance_pu) {
        return Err(PyValueError::new_err(format!(
            "tolerance_pu = {tolerance_pu}: must be within 1e-14 to 1e-3 pu"
        )));
    }
    if max_iterations == 0 {
        return Err(PyValueError::new_err("max_iterations must be at least 1"));
    }
    let solver = match solver {
        "auto" => SolverKind::Auto,
        "dense" => SolverKind::Dense,
        "sparse" => SolverKind::Sparse,
        other => {
            return Err(PyValueError::new_err(format!(
                "solver = {other:?}: expected 'auto', 'dense' or 'sparse'"
            )))
        }
    };
    Ok(SolveOptions {
        tolerance_pu,
        max_iterations,
        solver,
        strict_limits,
    })
}

/// The dtype of a result column, by its key (keys mean the same in every table): `str`,
/// `float64`, `int64`, `Int64` (nullable integer), `bool` or `boolean` (nullable bool).
fn dtype(table: &str, key: &str) -> &'static str {
    match key {
        "id" | "type" | "mode" | "input" | "output" | "from" | "to" | "line" | "at" | "at_limit"
        | "reference" | "element" | "quantity" => "str",
        "island" if table == "buses" => "Int64",
        "island" | "buses" => "int64",
        "in_service" => "bool",
        "target_met" => "boolean",
        _ => "float64",
    }
}

/// A cell as a Python value (`None` for an absent one).
fn cell(py: Python<'_>, v: Value<'_>) -> Py<PyAny> {
    match v {
        Value::Num(x) => obj(py, x),
        Value::Int(k) => obj(py, k),
        Value::Bool(b) => obj(py, b),
        Value::Text(s) => obj(py, s),
        Value::Owned(s) => obj(py, s),
        Value::None => py.None(),
    }
}

/// The columns of a table (those with a CSV key) as `(keys, columns of values, dtypes)`, built
/// from render's column list so the names are those of the CLI's CSV.
fn table_columns<'py, R>(
    py: Python<'py>,
    table: &str,
    columns: &[Column<R>],
    rows: &[R],
) -> PyResult<(Vec<&'static str>, Bound<'py, PyList>, Vec<&'static str>)> {
    let keyed: Vec<&Column<R>> = columns.iter().filter(|c| !c.key.is_empty()).collect();
    let keys: Vec<&'static str> = keyed.iter().map(|c| c.key).collect();
    let dtypes = keys.iter().map(|k| dtype(table, k)).collect();
    let data = PyList::empty(py);
    for c in &keyed {
        let col = PyList::new(py, rows.iter().map(|r| cell(py, (c.value)(r))))?;
        data.append(col)?;
    }
    Ok((keys, data, dtypes))
}

/// A validated grid: a case read from a file or text, generated, or imported. Immutable: the
/// `with_*` methods return a new, validated grid.
#[pyclass(frozen, module = "hvdcflow")]
struct Grid {
    grid: Arc<hvdcflow::Grid>,
}

impl Grid {
    fn wrap(grid: hvdcflow::Grid) -> Grid {
        Grid { grid: Arc::new(grid) }
    }
}

#[pymethods]
impl Grid {
    /// The case name (may be empty).
    #[getter]
    fn name(&self) -> &str {
        self.grid.name()
    }

    /// The power base S_base, MW (the whole grid, all poles together).
    #[getter]
    fn base_power_mw(&self) -> f64 {
        self.grid.bases().power_mw
    }

    /// The voltage base V_base, kV (pole to pole for bipolar and symmetric monopole).
    #[getter]
    fn base_voltage_kv(&self) -> f64 {
        self.grid.bases().voltage_kv
    }

    /// The configuration: 'bipolar', 'symmetric_monopole' or 'asymmetric_monopole'.
    #[getter]
    fn configuration(&self) -> &'static str {
        self.grid.bases().configuration.keyword()
    }

    /// Bus ids, in case order.
    #[getter]
    fn bus_ids(&self) -> Vec<String> {
        self.grid.buses().iter().map(|b| b.id.clone()).collect()
    }

    /// Line ids, in case order.
    #[getter]
    fn line_ids(&self) -> Vec<String> {
        self.grid.lines().iter().map(|l| l.id.clone()).collect()
    }

    /// PFC ids, in case order.
    #[getter]
    fn pfc_ids(&self) -> Vec<String> {
        self.grid.pfcs().iter().map(|p| p.id.clone()).collect()
    }

    /// DC/DC converter ids, in case order.
    #[getter]
    fn dcdc_ids(&self) -> Vec<String> {
        self.grid.dcdcs().iter().map(|d| d.id.clone()).collect()
    }

    fn __repr__(&self) -> String {
        format!(
            "<hvdcflow.Grid {:?}: {} buses, {} lines, {} PFCs, {} DC/DC converters>",
            self.grid.name(),
            self.grid.buses().len(),
            self.grid.lines().len(),
            self.grid.pfcs().len(),
            self.grid.dcdcs().len()
        )
    }

    /// Pickling (for multiprocessing and Dask): the grid travels as its TOML text, which reads
    /// back to the same grid.
    fn __reduce__<'py>(&self, py: Python<'py>) -> PyResult<(Bound<'py, PyAny>, (String, String))> {
        let parse = py.import("hvdcflow._native")?.getattr("parse_case")?;
        Ok((parse, (hvdcflow::to_toml(&self.grid), "<pickle>".to_string())))
    }

    /// The grid as a TOML case file (reads back to the same grid). The GIL is released while
    /// writing.
    fn to_toml(&self, py: Python<'_>) -> String {
        let grid = &*self.grid;
        py.detach(|| hvdcflow::to_toml(grid))
    }

    /// The grid as a MATACDC 1.0 DC case (a MATLAB function file). `pfc='refuse'` (default)
    /// refuses a grid with an in-service PFC or DC/DC converter; `pfc='blocked'` writes PFCs
    /// blocked (n_H = 0, their two buses merged). What the mapping changes or drops is issued as
    /// Python warnings (UserWarning).
    #[pyo3(signature = (pfc = "refuse"))]
    fn export_matacdc(&self, py: Python<'_>, pfc: &str) -> PyResult<String> {
        let pfc = match pfc {
            "refuse" => PfcExport::Refuse,
            "blocked" => PfcExport::Blocked,
            other => {
                return Err(PyValueError::new_err(format!(
                    "pfc = {other:?}: expected 'refuse' or 'blocked'"
                )))
            }
        };
        let out =
            hvdcflow::export_matacdc(&self.grid, &ExportOptions { pfc }).map_err(|e| matacdc_err(py, &e))?;
        warn_all(py, &out.warnings)?;
        Ok(out.text)
    }

    /// Solves the power flow (Newton-Raphson with each controlling PFC's n_H in the Jacobian).
    ///
    /// tolerance_pu: largest mismatch accepted, pu power (1e-14 to 1e-3; default 1e-10).
    /// max_iterations: Newton iterations allowed (default 20).
    /// strict_limits: a target beyond a converter's limits raises SolveError (default: the
    ///     converter is held at its limit and target_met is False).
    /// solver: 'auto' (dense LU up to 12 unknowns, sparse above), 'dense' or 'sparse'.
    ///
    /// Returns a PowerFlow; raises SolveError (NotConvergedError when the iterations ran out)
    /// with the iterations, mismatch history and last iterate. The GIL is released while solving.
    #[pyo3(signature = (*, tolerance_pu = 1e-10, max_iterations = 20, strict_limits = false, solver = "auto"))]
    fn solve(
        &self,
        py: Python<'_>,
        tolerance_pu: f64,
        max_iterations: usize,
        strict_limits: bool,
        solver: &str,
    ) -> PyResult<PowerFlow> {
        let options = solve_options(tolerance_pu, max_iterations, strict_limits, solver)?;
        let grid = &*self.grid;
        let out = py.detach(|| hvdcflow::solve_diagnosed(grid, &options));
        match out {
            Ok(pf) => Ok(PowerFlow::new(pf, grid.bases())),
            Err(f) => Err(failure_err(py, &f)),
        }
    }

    /// This grid with one PFC's mode replaced (the CLI's --pfc), validated again. Give exactly
    /// one of: blocked=True (n_H = 0), n_h=VALUE (fixed ratio), p_pu= / p_mw= (power mode: the
    /// power out of the controlled line into its `at` end), i_ka= (current mode, kA per circuit).
    #[pyo3(signature = (id, *, blocked = false, n_h = None, p_pu = None, p_mw = None, i_ka = None))]
    #[allow(clippy::too_many_arguments)]
    fn with_pfc(
        &self,
        py: Python<'_>,
        id: &str,
        blocked: bool,
        n_h: Option<f64>,
        p_pu: Option<f64>,
        p_mw: Option<f64>,
        i_ka: Option<f64>,
    ) -> PyResult<Grid> {
        let mut settings = Vec::new();
        if blocked {
            settings.push(PfcSetting::Blocked);
        }
        settings.extend(n_h.map(PfcSetting::FixedNh));
        settings.extend(p_pu.map(PfcSetting::TargetPu));
        settings.extend(p_mw.map(PfcSetting::TargetMw));
        settings.extend(i_ka.map(PfcSetting::CurrentKa));
        let [setting] = settings[..] else {
            return Err(PyTypeError::new_err(
                "with_pfc takes exactly one of blocked=True, n_h=, p_pu=, p_mw=, i_ka=",
            ));
        };
        if let PfcSetting::FixedNh(x)
        | PfcSetting::TargetPu(x)
        | PfcSetting::TargetMw(x)
        | PfcSetting::CurrentKa(x) = setting
        {
            if !x.is_finite() {
                return Err(PyValueError::new_err(format!(
                    "pfc {id:?}: {x} is not a finite number"
                )));
            }
        }
        let ov = PfcOverride {
            id: id.to_string(),
            setting,
        };
        let grid = &*self.grid;
        py.detach(|| grid.with_override(&ov))
            .map(Grid::wrap)
            .map_err(|e| validation_err(py, &e))
    }

    /// This grid with one bus's set-points changed, validated again: p_mw= / p_pu= (a P bus's
    /// injection, + = generation), v_pu= (a slack bus's voltage), p_set_mw= / p_set_pu= /
    /// v_set_pu= (a droop bus's set-points), in_service= (True / False). The bus keeps its type.
    #[pyo3(signature = (id, *, p_mw = None, p_pu = None, v_pu = None, p_set_mw = None, p_set_pu = None, v_set_pu = None, in_service = None))]
    #[allow(clippy::too_many_arguments)]
    fn with_bus(
        &self,
        py: Python<'_>,
        id: &str,
        p_mw: Option<f64>,
        p_pu: Option<f64>,
        v_pu: Option<f64>,
        p_set_mw: Option<f64>,
        p_set_pu: Option<f64>,
        v_set_pu: Option<f64>,
        in_service: Option<bool>,
    ) -> PyResult<Grid> {
        let grid = &*self.grid;
        let Some(b) = grid.bus_index(id) else {
            return Err(PyKeyError::new_err(format!(
                "bus {id:?}: no such bus in the case"
            )));
        };
        let s_base = grid.bases().power_mw;
        let both = |a: Option<f64>, b: Option<f64>, names: &str| -> PyResult<Option<f64>> {
            match (a, b) {
                (Some(_), Some(_)) => Err(PyTypeError::new_err(format!("give only one of {names}"))),
                (Some(mw), None) => Ok(Some(mw)),
                (None, Some(pu)) => Ok(Some(pu * s_base)),
                (None, None) => Ok(None),
            }
        };
        let p = both(p_mw, p_pu, "p_mw, p_pu")?;
        let p_set = both(p_set_mw, p_set_pu, "p_set_mw, p_set_pu")?;
        let kind = grid.bus(b).kind.clone();
        let keyword = kind.keyword();
        let mismatch = |field: &str| {
            let (element, key) = ("bus", field.to_string());
            raise::<ValidationError>(
                py,
                format!("bus \"{id}\": field {field}: a {keyword} bus has no such set-point"),
                vec![
                    ("element", obj(py, element)),
                    ("id", obj(py, id)),
                    ("field", obj(py, key)),
                ],
            )
        };
        let new_kind = match kind {
            BusKind::P { p_mw } => {
                if let Some(f) = [(v_pu, "v_pu"), (p_set, "p_set_mw"), (v_set_pu, "v_set_pu")]
                    .iter()
                    .find_map(|(x, f)| x.map(|_| *f))
                {
                    return Err(mismatch(f));
                }
                BusKind::P {
                    p_mw: p.unwrap_or(p_mw),
                }
            }
            BusKind::Slack { v_pu: v } => {
                if let Some(f) = [(p, "p_mw"), (p_set, "p_set_mw"), (v_set_pu, "v_set_pu")]
                    .iter()
                    .find_map(|(x, f)| x.map(|_| *f))
                {
                    return Err(mismatch(f));
                }
                BusKind::Slack {
                    v_pu: v_pu.unwrap_or(v),
                }
            }
            BusKind::Droop {
                v_set_pu: vs,
                p_set_mw: ps,
                droop_pu,
                deadband_pu,
            } => {
                if let Some(f) = [(p, "p_mw"), (v_pu, "v_pu")]
                    .iter()
                    .find_map(|(x, f)| x.map(|_| *f))
                {
                    return Err(mismatch(f));
                }
                BusKind::Droop {
                    v_set_pu: v_set_pu.unwrap_or(vs),
                    p_set_mw: p_set.unwrap_or(ps),
                    droop_pu,
                    deadband_pu,
                }
            }
        };
        py.detach(|| {
            grid.edit(|g| {
                g.buses[b.0].kind = new_kind;
                if let Some(on) = in_service {
                    g.buses[b.0].in_service = on;
                }
            })
        })
        .map(Grid::wrap)
        .map_err(|e| validation_err(py, &e))
    }

    /// This grid with the elements `ids` (buses, lines, PFCs or DC/DC converters, by id) out of
    /// service, validated again. An id that names no element raises KeyError, one that names
    /// elements of two kinds raises ValueError.
    fn with_out_of_service(&self, py: Python<'_>, ids: Vec<String>) -> PyResult<Grid> {
        let grid = &*self.grid;
        let mut found = Vec::new();
        for id in &ids {
            let hits: Vec<hvdcflow::ElementIx> = [
                grid.bus_index(id).map(hvdcflow::ElementIx::Bus),
                grid.line_index(id).map(hvdcflow::ElementIx::Line),
                grid.pfc_index(id).map(hvdcflow::ElementIx::Pfc),
                grid.dcdc_index(id).map(hvdcflow::ElementIx::Dcdc),
            ]
            .into_iter()
            .flatten()
            .collect();
            match hits[..] {
                [e] => found.push(e),
                [] => return Err(PyKeyError::new_err(format!("{id:?}: no element has this id"))),
                _ => {
                    return Err(PyValueError::new_err(format!(
                        "{id:?}: elements of several kinds have this id"
                    )))
                }
            }
        }
        py.detach(|| {
            grid.edit(|g| {
                for e in &found {
                    match *e {
                        hvdcflow::ElementIx::Bus(b) => g.buses[b.0].in_service = false,
                        hvdcflow::ElementIx::Line(l) => g.lines[l.0].in_service = false,
                        hvdcflow::ElementIx::Pfc(p) => g.pfcs[p.0].in_service = false,
                        hvdcflow::ElementIx::Dcdc(d) => g.dcdcs[d.0].in_service = false,
                    }
                }
            })
        })
        .map(Grid::wrap)
        .map_err(|e| validation_err(py, &e))
    }

    /// A prepared solver of this grid: its problem laid out once, the factorization's symbolic
    /// analysis reused, each solve warm-started from the last one (see Prepared.solve).
    #[pyo3(signature = (*, tolerance_pu = 1e-10, max_iterations = 20, strict_limits = false, solver = "auto"))]
    fn prepare(
        &self,
        py: Python<'_>,
        tolerance_pu: f64,
        max_iterations: usize,
        strict_limits: bool,
        solver: &str,
    ) -> PyResult<Prepared> {
        let options = solve_options(tolerance_pu, max_iterations, strict_limits, solver)?;
        let grid = self.grid.clone();
        let cell = py.detach(|| PreparedCell::new(grid, |g| hvdcflow::Prepared::new(g, &options)));
        Ok(Prepared {
            cell: Mutex::new(cell),
            targets: Mutex::new(HashMap::new()),
        })
    }

    /// Sweeps one PFC's set-point over `steps` evenly spaced values from `start` to `stop` (both
    /// included), each point warm-started, chunks solved in parallel (the CLI's `sweep`).
    ///
    /// quantity: 'p_pu' or 'p_mw' (power target, power mode), 'i_ka' (current target, kA per
    ///     circuit, current mode) or 'n_h' (fixed ratio).
    ///
    /// Returns a DataFrame with the CLI's `sweep --format csv` columns: the swept value
    /// (p_target_pu, p_target_mw, i_target_ka or n_h_set), converged, iterations, n_h, dv_kv,
    /// converter_mw, target_met, at_limit, p_line_mw, losses_mw, slack_mw, violations,
    /// worst_line, worst_loading_percent, '<line id>.loading_percent' per line, error.
    #[pyo3(signature = (pfc, start, stop, steps, *, quantity = "p_pu", progress = false, tolerance_pu = 1e-10, max_iterations = 20, strict_limits = false, solver = "auto"))]
    #[allow(clippy::too_many_arguments)]
    fn sweep(
        &self,
        py: Python<'_>,
        pfc: String,
        start: f64,
        stop: f64,
        steps: usize,
        quantity: &str,
        progress: bool,
        tolerance_pu: f64,
        max_iterations: usize,
        strict_limits: bool,
        solver: &str,
    ) -> PyResult<Py<PyAny>> {
        let options = solve_options(tolerance_pu, max_iterations, strict_limits, solver)?;
        let quantity: SweepQuantity = quantity.parse().map_err(|e: String| PyValueError::new_err(e))?;
        let spec = SweepSpec {
            pfc,
            quantity,
            from: start,
            to: stop,
            steps,
        };
        let grid = &*self.grid;
        let bar = Bar::new(progress, spec.steps as u64, "sweep");
        let out = py.detach(|| sweep_with_progress(grid, &spec, &options, &|n| bar.inc(n)));
        bar.finish(py);
        let s = out.map_err(|e| PyValueError::new_err(e.to_string()))?;
        study_frame(py, &s.to_csv(), &["at_limit", "worst_line", "error"])
    }

    /// Ranks every line end as a PFC location by the n_H and converter rating needed to shift the
    /// line's flow by `shift_mw` (the CLI's `place`); `lines`: only these lines' ends. Returns a
    /// DataFrame with the CLI's `place --format csv` columns.
    #[pyo3(signature = (*, shift_mw = 50.0, lines = None, progress = false, tolerance_pu = 1e-10, max_iterations = 20, strict_limits = false, solver = "auto"))]
    #[allow(clippy::too_many_arguments)]
    fn place(
        &self,
        py: Python<'_>,
        shift_mw: f64,
        lines: Option<Vec<String>>,
        progress: bool,
        tolerance_pu: f64,
        max_iterations: usize,
        strict_limits: bool,
        solver: &str,
    ) -> PyResult<Py<PyAny>> {
        let options = solve_options(tolerance_pu, max_iterations, strict_limits, solver)?;
        let opts = PlaceOptions { shift_mw, lines };
        let grid = &*self.grid;
        // Two candidates per selected line in service.
        let selected = grid
            .lines()
            .iter()
            .filter(|l| l.in_service && opts.lines.as_ref().is_none_or(|ls| ls.contains(&l.id)))
            .count();
        let bar = Bar::new(progress, 2 * selected as u64, "place");
        let out = py.detach(|| place_with_progress(grid, &opts, &options, &|done| bar.set(done)));
        bar.finish(py);
        match out {
            Ok(r) => study_frame(py, &r.to_csv(), &["line", "end", "new_bus", "note"]),
            Err(hvdcflow::studies::PlaceError::Base(e)) => Err(solve_err(py, &e)),
            Err(e) => Err(PyValueError::new_err(e.to_string())),
        }
    }

    /// The N-1 screen: each in-service line out in turn (and with converters=True each converter
    /// bus), solved with the PFCs blocked and in their modes (the CLI's `contingency`).
    /// dcdc_fallback: 'keep-ratio' (default) or 'none'. Returns a DataFrame with the CLI's
    /// `contingency --format csv` columns.
    #[pyo3(signature = (*, converters = false, dcdc_fallback = "keep-ratio", progress = false, tolerance_pu = 1e-10, max_iterations = 20, strict_limits = false, solver = "auto"))]
    #[allow(clippy::too_many_arguments)]
    fn contingency(
        &self,
        py: Python<'_>,
        converters: bool,
        dcdc_fallback: &str,
        progress: bool,
        tolerance_pu: f64,
        max_iterations: usize,
        strict_limits: bool,
        solver: &str,
    ) -> PyResult<Py<PyAny>> {
        let options = solve_options(tolerance_pu, max_iterations, strict_limits, solver)?;
        let dcdc_fallback = match dcdc_fallback {
            "keep-ratio" | "keep_ratio" => DcdcFallback::KeepRatio,
            "none" => DcdcFallback::None,
            other => {
                return Err(PyValueError::new_err(format!(
                    "dcdc_fallback = {other:?}: expected 'keep-ratio' or 'none'"
                )))
            }
        };
        let opts = ContingencyOptions {
            converters,
            dcdc_fallback,
            ..ContingencyOptions::default()
        };
        let grid = &*self.grid;
        let n = hvdcflow::studies::contingency::outages(grid, &opts).len() as u64;
        let bar = Bar::new(progress, n, "contingency");
        let report = py.detach(|| contingency_with_progress(grid, &opts, &options, &|k| bar.inc(k)));
        bar.finish(py);
        study_frame(
            py,
            &report.to_csv(),
            &[
                "element",
                "id",
                "run",
                "outcome",
                "worst_line",
                "fallbacks",
                "error",
            ],
        )
    }

    /// Solves one power flow per row of a profile (the CLI's `timeseries`): chunks of 256 rows
    /// solved in parallel (rayon) with the GIL released, each step warm-started from the previous.
    ///
    /// profile: a DataFrame whose columns are '<element id>.<field>' (the README's profile
    ///     contract: p_mw / p_pu of a P bus, p_target_mw / p_target_pu of a PFC, in_service 0/1,
    ///     ...; NaN keeps the case value) with an optional 'step' column (else the index labels
    ///     the steps), or the path of a profile CSV file.
    /// steps: (start, stop) data rows to solve (0-based, stop exclusive), or None for all.
    /// progress: draw a progress bar on standard error.
    ///
    /// Returns a DataFrame with the CLI's output columns in order: step, converged, iterations,
    /// max_mismatch_pu, losses_mw, '<bus>.v_pu', '<bus>.p_mw', '<line>.p_from_mw',
    /// '<line>.p_to_mw', '<line>.loading_percent', '<pfc>.n_h', '<pfc>.p_mw',
    /// '<pfc>.converter_mw', '<pfc>.target_met', violations, error. A failed step has
    /// converged False, NaN state and its reason in error. Raises ProfileError for a bad profile.
    #[pyo3(signature = (profile, *, steps = None, progress = false, parallel = true, warm_start = true, tolerance_pu = 1e-10, max_iterations = 20, strict_limits = false, solver = "auto"))]
    #[allow(clippy::too_many_arguments)]
    fn timeseries(
        &self,
        py: Python<'_>,
        profile: &Bound<'_, PyAny>,
        steps: Option<(usize, usize)>,
        progress: bool,
        parallel: bool,
        warm_start: bool,
        tolerance_pu: f64,
        max_iterations: usize,
        strict_limits: bool,
        solver: &str,
    ) -> PyResult<Py<PyAny>> {
        let solve = solve_options(tolerance_pu, max_iterations, strict_limits, solver)?;
        let frames = py.import("hvdcflow._frames")?;
        let grid = &*self.grid;
        let is_path: bool = frames.call_method1("is_path", (profile,))?.extract()?;
        let (profile, step_values) = if is_path {
            let path: std::path::PathBuf = profile.extract()?;
            let p = py
                .detach(|| Profile::load(&path, grid))
                .map_err(|e| profile_err(py, &e))?;
            (p, None)
        } else {
            let parts = frames.call_method1("profile_parts", (profile,))?;
            let (headers, labels, values, step_values): (Vec<String>, Vec<String>, Vec<u8>, Py<PyAny>) =
                parts.extract()?;
            let p = py
                .detach(|| {
                    let text = profile_text(&headers, &labels, &values);
                    Profile::parse(&text, "<DataFrame>", grid)
                })
                .map_err(|e| profile_err(py, &e))?;
            (p, Some(step_values))
        };
        let options = TimeSeriesOptions {
            solve,
            steps: steps.map(|(a, b)| a..b),
            parallel,
            warm_start,
            ..TimeSeriesOptions::default()
        };
        let range = hvdcflow::timeseries::step_range(&profile, options.steps.clone());
        let bar = Bar::new(progress, range.len() as u64, "timeseries");
        let results = py
            .detach(|| hvdcflow::timeseries::run_with_progress(grid, &profile, &options, &|n| bar.inc(n)))
            .map_err(|e| PyValueError::new_err(e.to_string()))?;
        bar.finish(py);
        let (names, data, dtypes) = timeseries_columns(py, grid, &profile, &results)?;
        let rows: Vec<usize> = results.iter().map(|r| r.row).collect();
        Ok(frames
            .call_method1("timeseries_frame", (names, data, dtypes, step_values, rows))?
            .unbind())
    }
}

/// A profile's CSV text from its headers, step labels and row-major values (NaN: an empty cell,
/// which keeps the case value), numbers written so that they read back to the same f64.
fn profile_text(headers: &[String], labels: &[String], values: &[u8]) -> String {
    use std::fmt::Write;
    let field = hvdcflow::io::csv::field;
    let n = headers.len();
    let mut text = String::with_capacity(16 * (n + 1) * (labels.len() + 1));
    text.push_str("step");
    for h in headers {
        text.push(',');
        text.push_str(&field(h));
    }
    text.push('\n');
    let mut x = values.chunks_exact(8).map(|b| {
        let mut a = [0u8; 8];
        a.copy_from_slice(b);
        f64::from_ne_bytes(a)
    });
    for label in labels {
        text.push_str(&field(label));
        for _ in 0..n {
            text.push(',');
            match x.next() {
                Some(v) if v.is_nan() => {}
                Some(v) => {
                    let _ = write!(text, "{v}");
                }
                None => {}
            }
        }
        text.push('\n');
    }
    text
}

/// A study's CSV text as a DataFrame with the same columns (`str_columns` read as text).
fn study_frame(py: Python<'_>, csv: &str, str_columns: &[&str]) -> PyResult<Py<PyAny>> {
    let frames = py.import("hvdcflow._frames")?;
    Ok(frames
        .call_method1("read_csv", (csv, str_columns.to_vec()))?
        .unbind())
}

/// The time series' output columns in the contract's order (`hvdcflow::timeseries::columns`):
/// `(names, columns, dtypes)`, a float column as the bytes of its f64 values (NaN where the CLI's
/// CSV has an empty cell), every other column as a list.
fn timeseries_columns<'py>(
    py: Python<'py>,
    grid: &hvdcflow::Grid,
    profile: &Profile,
    results: &[hvdcflow::StepResult],
) -> PyResult<(Vec<String>, Bound<'py, PyList>, Vec<&'static str>)> {
    use hvdcflow::StepState;
    let names = hvdcflow::timeseries::columns(grid);
    let (nb, nl, np) = (grid.buses().len(), grid.lines().len(), grid.pfcs().len());
    let n = results.len();
    let data = PyList::empty(py);
    let mut dtypes: Vec<&'static str> = Vec::with_capacity(names.len());
    let floats = |f: &dyn Fn(&StepState) -> f64| -> Bound<'py, PyBytes> {
        let mut bytes = Vec::with_capacity(8 * n);
        for r in results {
            let x = r.state.as_ref().map_or(f64::NAN, f);
            bytes.extend_from_slice(&x.to_ne_bytes());
        }
        PyBytes::new(py, &bytes)
    };
    let labels = profile.labels();
    data.append(PyList::new(
        py,
        results
            .iter()
            .map(|r| labels.get(r.row).cloned().unwrap_or_default()),
    )?)?;
    dtypes.push("str");
    data.append(PyList::new(py, results.iter().map(|r| r.converged))?)?;
    dtypes.push("bool");
    data.append(PyList::new(py, results.iter().map(|r| r.iterations))?)?;
    dtypes.push("int64");
    let mut mm = Vec::with_capacity(8 * n);
    for r in results {
        let x = if r.max_mismatch_pu.is_finite() {
            r.max_mismatch_pu
        } else {
            f64::NAN
        };
        mm.extend_from_slice(&x.to_ne_bytes());
    }
    data.append(PyBytes::new(py, &mm))?;
    dtypes.push("float64");
    data.append(floats(&|s| s.losses_mw))?;
    dtypes.push("float64");
    for k in 0..nb {
        data.append(floats(&|s| s.bus_v_pu[k]))?;
        data.append(floats(&|s| s.bus_p_mw[k]))?;
        dtypes.extend(["float64", "float64"]);
    }
    for k in 0..nl {
        data.append(floats(&|s| s.line_p_from_mw[k]))?;
        data.append(floats(&|s| s.line_p_to_mw[k]))?;
        data.append(floats(&|s| s.line_loading_percent[k].unwrap_or(f64::NAN)))?;
        dtypes.extend(["float64", "float64", "float64"]);
    }
    for k in 0..np {
        data.append(floats(&|s| s.pfc_n_h[k]))?;
        data.append(floats(&|s| s.pfc_p_mw[k]))?;
        data.append(floats(&|s| s.pfc_converter_mw[k]))?;
        data.append(PyList::new(
            py,
            results
                .iter()
                .map(|r| r.state.as_ref().and_then(|s| s.pfc_target_met[k])),
        )?)?;
        dtypes.extend(["float64", "float64", "float64", "boolean"]);
    }
    data.append(PyList::new(
        py,
        results.iter().map(|r| r.state.as_ref().map(|s| s.violations)),
    )?)?;
    dtypes.push("Int64");
    data.append(PyList::new(
        py,
        results.iter().map(|r| r.error.as_ref().map(|e| e.to_string())),
    )?)?;
    dtypes.push("str");
    if data.len() != names.len() {
        return Err(PyValueError::new_err(format!(
            "internal: {} time-series columns built, the contract has {}",
            data.len(),
            names.len()
        )));
    }
    Ok((names, data, dtypes))
}

/// Progress on Python's `sys.stderr` (so that Jupyter shows it too), only when asked
/// (`progress=True`): `WHAT: DONE/TOTAL` redrawn at most every 0.2 s from the worker threads (each
/// redraw takes the GIL for a moment), and a last line with the time taken.
struct Bar {
    on: bool,
    total: u64,
    what: &'static str,
    done: AtomicU64,
    start: Instant,
    last: Mutex<Instant>,
}

impl Bar {
    fn new(on: bool, total: u64, what: &'static str) -> Bar {
        let now = Instant::now();
        Bar {
            on,
            total,
            what,
            done: AtomicU64::new(0),
            start: now,
            last: Mutex::new(now),
        }
    }

    /// `n` more done.
    fn inc(&self, n: usize) {
        if self.on {
            let done = self.done.fetch_add(n as u64, Ordering::Relaxed) + n as u64;
            self.draw(done);
        }
    }

    /// `done` done so far.
    fn set(&self, done: usize) {
        if self.on {
            let done = self
                .done
                .fetch_max(done as u64, Ordering::Relaxed)
                .max(done as u64);
            self.draw(done);
        }
    }

    fn draw(&self, done: u64) {
        let Ok(mut last) = self.last.try_lock() else {
            return;
        };
        if last.elapsed() >= Duration::from_millis(200) {
            *last = Instant::now();
            drop(last);
            let line = format!("\r{}: {done}/{}", self.what, self.total);
            Python::attach(|py| write_stderr(py, &line));
        }
    }

    fn finish(&self, py: Python<'_>) {
        if self.on {
            let line = format!(
                "\r{}: {}/{} in {:.2} s\n",
                self.what,
                self.done.load(Ordering::Relaxed),
                self.total,
                self.start.elapsed().as_secs_f64()
            );
            write_stderr(py, &line);
        }
    }
}

/// Writes `text` to Python's `sys.stderr` (errors ignored: progress is not worth failing for).
fn write_stderr(py: Python<'_>, text: &str) {
    if let Ok(err) = py.import("sys").and_then(|sys| sys.getattr("stderr")) {
        let _ = err.call_method1("write", (text,));
        let _ = err.call_method0("flush");
    }
}

/// Issues each of `warnings` as a Python UserWarning.
fn warn_all(py: Python<'_>, warnings: &[String]) -> PyResult<()> {
    let category = py.get_type::<pyo3::exceptions::PyUserWarning>();
    for w in warnings {
        let msg = std::ffi::CString::new(w.replace('\0', " ")).unwrap_or_default();
        PyErr::warn(py, &category, &msg, 1)?;
    }
    Ok(())
}

/// The dependent of [`PreparedCell`]: a prepared problem borrowing the grid.
type PreparedOf<'a> = hvdcflow::Prepared<'a>;

self_cell::self_cell!(
    /// A grid and the prepared problem that borrows it, kept together.
    struct PreparedCell {
        owner: Arc<hvdcflow::Grid>,
        #[not_covariant]
        dependent: PreparedOf,
    }
);

/// The guard of `m`, also after a panic while it was held (a panic surfaces in Python as
/// PanicException; the state it left is a prepared problem between two set-points, still usable).
fn lock<T>(m: &Mutex<T>) -> std::sync::MutexGuard<'_, T> {
    m.lock().unwrap_or_else(std::sync::PoisonError::into_inner)
}

/// A grid prepared for many solves: its problem is laid out once, the factorization's symbolic
/// analysis is reused, each solve starts from the last solution, and set-points change in place.
#[pyclass(frozen, module = "hvdcflow")]
struct Prepared {
    cell: Mutex<PreparedCell>,
    /// The targets of each set of set-point keys seen, resolved once.
    targets: Mutex<HashMap<Vec<String>, Vec<Target>>>,
}

#[pymethods]
impl Prepared {
    /// Applies set-points and solves (the GIL released), warm-started from the last solution.
    ///
    /// Set-points are given as a mapping and/or keyword arguments whose keys are the time-series
    /// profile's columns, `'<element id>.<field>'`, e.g. `p.solve({'SPDC-1.p_target_mw': 200})`
    /// or `p.solve(**{'Bb-C2.p_mw': 400})`: p_mw / p_pu of a P bus, v_pu of a slack bus,
    /// p_set_mw / p_set_pu / v_set_pu of a droop bus, p_target_mw / p_target_pu / i_target_ka / n_h
    /// of a PFC in its mode, p_mw / p_pu of a DC/DC converter in power mode. A set-point stays
    /// until it is set again (on a SetPointError, those before the rejected one stay set).
    /// Outages (`in_service`) change the structure: use Grid.with_out_of_service and prepare
    /// that grid. Returns a PowerFlow; raises ProfileError for an unknown element or field,
    /// SetPointError for a value out of bounds, SolveError when the solve fails.
    #[pyo3(signature = (set_points = None, **kwargs))]
    fn solve(
        &self,
        py: Python<'_>,
        set_points: Option<&Bound<'_, PyDict>>,
        kwargs: Option<&Bound<'_, PyDict>>,
    ) -> PyResult<PowerFlow> {
        let mut keys: Vec<String> = Vec::new();
        let mut values: Vec<f64> = Vec::new();
        for d in [set_points, kwargs].into_iter().flatten() {
            for (k, v) in d.iter() {
                keys.push(k.extract()?);
                values.push(v.extract()?);
            }
        }
        let mut set = Vec::with_capacity(keys.len());
        if !keys.is_empty() {
            let mut cache = lock(&self.targets);
            let targets = match cache.get(&keys) {
                Some(t) => t.clone(),
                None => {
                    let cell = lock(&self.cell);
                    let header = format!("step,{}\n", keys.join(","));
                    let profile = Profile::parse(&header, "<set-points>", cell.borrow_owner())
                        .map_err(|e| profile_err(py, &e))?;
                    let t = profile.targets().to_vec();
                    cache.insert(keys.clone(), t.clone());
                    t
                }
            };
            for ((t, x), k) in targets.iter().zip(&values).zip(&keys) {
                match t.set_point(*x) {
                    Some(sp) => set.push((sp, k)),
                    None => {
                        return Err(raise::<SetPointError>(
                            py,
                            format!("{k}: an outage changes the grid's structure: use Grid.with_out_of_service and prepare that grid"),
                            vec![("element", obj(py, k.clone()))],
                        ))
                    }
                }
            }
        }
        enum Fail {
            Set(String, RsSetPointError),
            Solve(Box<SolveFailure>),
        }
        let out = py.detach(|| {
            let mut cell = lock(&self.cell);
            let bases = cell.borrow_owner().bases();
            cell.with_dependent_mut(|_, p| {
                for (sp, k) in &set {
                    p.apply(sp).map_err(|e| Fail::Set((*k).clone(), e))?;
                }
                p.solve_diagnosed().map_err(Fail::Solve)
            })
            .map(|pf| (pf, bases))
        });
        match out {
            Ok((pf, bases)) => Ok(PowerFlow::new(pf, bases)),
            Err(Fail::Set(k, e)) => Err(raise::<SetPointError>(
                py,
                format!("{k}: {e}"),
                vec![("element", obj(py, k))],
            )),
            Err(Fail::Solve(f)) => Err(failure_err(py, &f)),
        }
    }

    /// Forgets the warm start: the next solve starts flat.
    fn reset_start(&self) -> PyResult<()> {
        let mut cell = lock(&self.cell);
        cell.with_dependent_mut(|_, p| p.reset_start());
        Ok(())
    }

    /// The grid this solver was prepared from (without the set-points applied since).
    #[getter]
    fn grid(&self) -> PyResult<Grid> {
        let cell = lock(&self.cell);
        Ok(Grid {
            grid: cell.borrow_owner().clone(),
        })
    }
}

/// A solved power flow. Tables are pandas DataFrames indexed by element id (`.islands` by island,
/// `.violations` by row) whose columns are the CLI's CSV columns (same names and units; with
/// `reset_index()` exactly the CSV's); they are built on first access.
#[pyclass(frozen, module = "hvdcflow")]
struct PowerFlow {
    pf: hvdcflow::PowerFlow,
    bases: hvdcflow::Bases,
    frames: [PyOnceLock<Py<PyAny>>; 6],
}

impl PowerFlow {
    fn new(pf: hvdcflow::PowerFlow, bases: hvdcflow::Bases) -> PowerFlow {
        PowerFlow {
            pf,
            bases,
            frames: std::array::from_fn(|_| PyOnceLock::new()),
        }
    }

    /// Table `k` (0 buses, 1 lines, 2 pfcs, 3 dcdcs, 4 islands, 5 violations), built once.
    fn frame(&self, py: Python<'_>, k: usize) -> PyResult<Py<PyAny>> {
        self.frames[k]
            .get_or_try_init(py, || {
                let pf = &self.pf;
                let (index, (keys, data, dtypes)) = match k {
                    0 => (Some("id"), table_columns(py, "buses", &BUSES, &pf.buses)?),
                    1 => (Some("id"), table_columns(py, "lines", &LINES, &pf.lines)?),
                    2 => (Some("id"), table_columns(py, "pfcs", &PFCS, &pf.pfcs)?),
                    3 => (Some("id"), table_columns(py, "dcdcs", &DCDCS, &pf.dcdcs)?),
                    4 => (
                        Some("island"),
                        table_columns(py, "islands", &ISLANDS, &pf.islands)?,
                    ),
                    _ => (
                        None,
                        table_columns(py, "violations", &VIOLATIONS, &pf.violations)?,
                    ),
                };
                let frames = py.import("hvdcflow._frames")?;
                Ok(frames
                    .call_method1("table", (keys, data, dtypes, index))?
                    .unbind())
            })
            .map(|f| f.clone_ref(py))
    }
}

#[pymethods]
impl PowerFlow {
    /// The case name.
    #[getter]
    fn case(&self) -> &str {
        &self.pf.case
    }

    /// True (a PowerFlow is only returned by a solve that converged).
    #[getter]
    fn converged(&self) -> bool {
        self.pf.converged
    }

    /// Newton iterations of the last run.
    #[getter]
    fn iterations(&self) -> usize {
        self.pf.iterations
    }

    /// Largest mismatch at the solution, pu power.
    #[getter]
    fn max_mismatch_pu(&self) -> f64 {
        self.pf.max_mismatch_pu
    }

    /// Largest mismatch at each iterate, pu, from the initial guess.
    #[getter]
    fn mismatch_history_pu(&self) -> Vec<f64> {
        self.pf.mismatch_history_pu.clone()
    }

    /// Line losses (series and shunt), MW.
    #[getter]
    fn losses_mw(&self) -> f64 {
        self.pf.losses_mw
    }

    /// Line losses (series and shunt), pu.
    #[getter]
    fn losses_pu(&self) -> f64 {
        self.pf.losses_pu
    }

    /// Shunt losses, MW.
    #[getter]
    fn shunt_losses_mw(&self) -> f64 {
        self.pf.shunt_losses_mw
    }

    /// Buses (buses.csv): type, v_pu, v_kv, p_pu, p_mw (net injection, + = generation), island,
    /// in_service; indexed by id.
    #[getter]
    fn buses(&self, py: Python<'_>) -> PyResult<Py<PyAny>> {
        self.frame(py, 0)
    }

    /// Lines (lines.csv): from, to, p_from_pu, p_to_pu, p_from_mw, p_to_mw (power from that end
    /// into the line), loss_pu, loss_mw, i_ka, loading_percent, in_service; indexed by id.
    #[getter]
    fn lines(&self, py: Python<'_>) -> PyResult<Py<PyAny>> {
        self.frame(py, 1)
    }

    /// PFCs (pfcs.csv): mode, input, output, n_h, dv_kv, p_pu, p_mw (output -> input),
    /// converter_mw (|dV I|), line, at, p_target_pu, p_line_pu, i_target_ka, i_line_ka, target_met,
    /// at_limit, in_service; indexed by id.
    #[getter]
    fn pfcs(&self, py: Python<'_>) -> PyResult<Py<PyAny>> {
        self.frame(py, 2)
    }

    /// DC/DC converters (dcdcs.csv): mode, input, output, ratio, v_in_kv, v_out_kv, p_mw,
    /// p_set_mw, loading_percent, target_met, at_limit, in_service; indexed by id.
    #[getter]
    fn dcdcs(&self, py: Python<'_>) -> PyResult<Py<PyAny>> {
        self.frame(py, 3)
    }

    /// DC islands (islands.csv): buses, base_voltage_kv, losses_mw, slack_p_mw, dcdc_in_mw,
    /// reference, droop_p_mw; indexed by island.
    #[getter]
    fn islands(&self, py: Python<'_>) -> PyResult<Py<PyAny>> {
        self.frame(py, 4)
    }

    /// Limit violations (violations.csv): element, id, quantity, value, limit.
    #[getter]
    fn violations(&self, py: Python<'_>) -> PyResult<Py<PyAny>> {
        self.frame(py, 5)
    }

    /// The CLI's JSON document (`solve --format json`): every result, the bases and the units.
    fn to_json(&self) -> String {
        hvdcflow::render::render_json_document(&self.pf, &self.bases)
    }

    /// The CLI's JSON document as a dict.
    fn to_dict<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        py.import("json")?.call_method1("loads", (self.to_json(),))
    }

    /// The result as the CLI's text tables (`solve`).
    fn to_text(&self) -> String {
        hvdcflow::render::render_table(&self.pf)
    }

    /// One value without building a DataFrame: `pf.value('pfcs', 'SPDC-1', 'n_h')`. `table` is
    /// 'buses', 'lines', 'pfcs' or 'dcdcs'; `key` a column of that table.
    fn value(&self, py: Python<'_>, table: &str, id: &str, key: &str) -> PyResult<Py<PyAny>> {
        fn find<R>(
            py: Python<'_>,
            cols: &[Column<R>],
            rows: &[R],
            id_of: fn(&R) -> &str,
            id: &str,
            key: &str,
        ) -> PyResult<Py<PyAny>> {
            let row = rows
                .iter()
                .find(|r| id_of(r) == id)
                .ok_or_else(|| PyKeyError::new_err(format!("{id:?}: no such element")))?;
            let col = cols
                .iter()
                .find(|c| c.key == key && !key.is_empty())
                .ok_or_else(|| PyKeyError::new_err(format!("{key:?}: no such column")))?;
            Ok(cell(py, (col.value)(row)))
        }
        let pf = &self.pf;
        match table {
            "buses" => find(py, &BUSES, &pf.buses, |r| &r.id, id, key),
            "lines" => find(py, &LINES, &pf.lines, |r| &r.id, id, key),
            "pfcs" => find(py, &PFCS, &pf.pfcs, |r| &r.id, id, key),
            "dcdcs" => find(py, &DCDCS, &pf.dcdcs, |r| &r.id, id, key),
            other => Err(PyKeyError::new_err(format!(
                "{other:?}: expected 'buses', 'lines', 'pfcs' or 'dcdcs'"
            ))),
        }
    }

    fn __repr__(&self) -> String {
        format!(
            "<hvdcflow.PowerFlow {:?}: converged in {} iterations, largest mismatch {:.1e} pu, losses {:.4} MW>",
            self.pf.case, self.pf.iterations, self.pf.max_mismatch_pu, self.pf.losses_mw
        )
    }
}

/// Reads a case: a TOML file, or a folder of CSV tables (grid.csv, buses.csv, lines.csv,
/// pfcs.csv, dcdcs.csv). Raises CaseError (file, line, element, id, key).
#[pyfunction]
fn load_case(py: Python<'_>, path: std::path::PathBuf) -> PyResult<Grid> {
    py.detach(|| hvdcflow::load_case(&path))
        .map(Grid::wrap)
        .map_err(|e| case_err(py, &e))
}

/// Parses a TOML case from text; `name` names it in error messages. Raises CaseError.
#[pyfunction]
#[pyo3(signature = (text, name = "<string>"))]
fn parse_case(py: Python<'_>, text: &str, name: &str) -> PyResult<Grid> {
    py.detach(|| hvdcflow::parse_case(text, name))
        .map(Grid::wrap)
        .map_err(|e| case_err(py, &e))
}

/// A realistic meshed test grid of `n` buses (plus one junction bus per PFC) with `pfcs`
/// power-mode PFCs; the same seed gives the same grid (the CLI's `generate`).
#[pyfunction]
#[pyo3(signature = (n, *, seed = 1, pfcs = 0))]
fn generate(py: Python<'_>, n: usize, seed: u64, pfcs: usize) -> PyResult<Grid> {
    let opts = GenerateOptions::new(n, seed).with_pfcs(pfcs);
    py.detach(|| hvdcflow::generate(&opts))
        .map(Grid::wrap)
        .map_err(|e| PyValueError::new_err(e.to_string()))
}

/// Imports a MATACDC 1.0 DC case (busdc, convdc, branchdc). converter_losses=True applies
/// MATACDC's converter loss model to constant-P converters. What the mapping estimates or drops
/// is issued as Python warnings (UserWarning). Raises CaseError (file, line).
#[pyfunction]
#[pyo3(signature = (path, *, converter_losses = false))]
fn import_matacdc(py: Python<'_>, path: std::path::PathBuf, converter_losses: bool) -> PyResult<Grid> {
    let opts = ImportOptions { converter_losses };
    let out = py
        .detach(|| hvdcflow::load_matacdc(&path, &opts))
        .map_err(|e| matacdc_err(py, &e))?;
    warn_all(py, &out.warnings)?;
    Ok(Grid::wrap(out.grid))
}

/// The CSV column keys of a power-flow table as the crate's render module describes them.
#[pyfunction]
fn _csv_header(table: &str) -> PyResult<String> {
    use hvdcflow::render::CsvTable;
    let t = match table {
        "buses" => CsvTable::Buses,
        "lines" => CsvTable::Lines,
        "pfcs" => CsvTable::Pfcs,
        "dcdcs" => CsvTable::Dcdcs,
        "islands" => CsvTable::Islands,
        "violations" => CsvTable::Violations,
        "summary" => CsvTable::Summary,
        other => return Err(PyKeyError::new_err(other.to_string())),
    };
    Ok(t.header())
}

/// The extension module.
#[pymodule]
fn _native(m: &Bound<'_, PyModule>) -> PyResult<()> {
    let py = m.py();
    m.add_class::<Grid>()?;
    m.add_class::<Prepared>()?;
    m.add_class::<PowerFlow>()?;
    m.add_function(wrap_pyfunction!(load_case, m)?)?;
    m.add_function(wrap_pyfunction!(parse_case, m)?)?;
    m.add_function(wrap_pyfunction!(generate, m)?)?;
    m.add_function(wrap_pyfunction!(import_matacdc, m)?)?;
    m.add_function(wrap_pyfunction!(_csv_header, m)?)?;
    m.add("HvdcflowError", py.get_type::<HvdcflowError>())?;
    m.add("CaseError", py.get_type::<CaseError>())?;
    m.add("ValidationError", py.get_type::<ValidationError>())?;
    m.add("SolveError", py.get_type::<SolveError>())?;
    m.add("NotConvergedError", py.get_type::<NotConvergedError>())?;
    m.add("ProfileError", py.get_type::<ProfileError>())?;
    m.add("SetPointError", py.get_type::<SetPointError>())?;
    Ok(())
}
