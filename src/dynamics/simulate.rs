//! Time-domain simulation: the averaged model integrated piecewise between events with
//! diffsol's stiff solvers (BDF, or SDIRK with the TR-BDF2 / ESDIRK34 tableaux), each segment
//! started afresh from the state the last one ended in. Events never act inside the right-hand
//! side, so a trial step cannot fire one early: the integrator stops at each event time
//! (`set_stop_time`), the event changes the model, and a new segment starts.
//!
//! The secondary layer: at a `dispatch` event (and every `period_s`, when set) the static power
//! flow is solved on the grid with every set-point the events have given so far; what it finds is
//! dispatched `delay_s` later ([`AveragedModel::dispatch`]).

use diffsol::{
    NalgebraLU, NalgebraMat, OdeBuilder, OdeEquationsImplicit, OdeSolverConfig, OdeSolverMethod,
    OdeSolverStopReason,
};

use crate::dynamics::model::{AveragedModel, Outputs};
use crate::dynamics::scenario::{EventKind, Method, Scenario};
use crate::dynamics::DynamicsError;
use crate::io::profile::Target;
use crate::model::{Grid, PfcMode};
use crate::solution::{Flows, Prepared};
use crate::solve::SolveOptions;

type M = NalgebraMat<f64>;

/// The most integrator steps between two events before the run is abandoned as too stiff.
pub const MAX_STEPS_PER_SEGMENT: usize = 2_000_000;
type Ls = NalgebraLU<f64>;

/// A finished simulation: sampled outputs in engineering units, and what happened.
#[derive(Debug, Clone, PartialEq)]
pub struct Simulation {
    /// Column names after `t_s`: `<bus>.v_pu`, `<bus>.p_mw`, `<line>.p_from_mw`, `<line>.p_to_mw`,
    /// `<pfc>.n_h`, `<pfc>.p_mw`, `<pfc>.p_ref_mw`, `<pfc>.converter_mw`.
    pub columns: Vec<String>,
    /// Sample times, s.
    pub t_s: Vec<f64>,
    /// One row per sample, one value per column.
    pub rows: Vec<Vec<f64>>,
    /// What happened, in order: `(t_s, description)`.
    pub log: Vec<(f64, String)>,
    /// Integrator steps taken.
    pub steps: usize,
    /// The largest |dx/dt| at t = 0 (the initialisation check), pu/s.
    pub initial_derivative: f64,
    /// The state at the end.
    pub final_state: Vec<f64>,
}

impl Simulation {
    /// The samples of one column, by name.
    pub fn column(&self, name: &str) -> Option<Vec<f64>> {
        let k = self.columns.iter().position(|c| c == name)?;
        Some(self.rows.iter().map(|r| r[k]).collect())
    }

    /// The CSV: `t_s` then [`Simulation::columns`], one row per sample.
    pub fn to_csv(&self) -> String {
        let mut s = String::with_capacity(16 * (self.columns.len() + 1) * (self.rows.len() + 1));
        s.push_str("t_s");
        for c in &self.columns {
            s.push(',');
            s.push_str(c);
        }
        s.push('\n');
        for (t, row) in self.t_s.iter().zip(&self.rows) {
            s.push_str(&format!("{t}"));
            for x in row {
                s.push(',');
                if x.is_finite() {
                    s.push_str(&format!("{x}"));
                }
            }
            s.push('\n');
        }
        s
    }
}

/// What the loop does next.
#[derive(Debug, Clone)]
enum Action {
    Event(usize),
    Run,
    Apply(Box<Flows>),
}

/// Simulates `grid` through `scenario`, starting from its power flow (`options`); `progress` is
/// told the simulated time after each segment and every few hundred steps.
///
/// ```no_run
/// let grid = hvdcflow::load_case("data/cigre_dcs3.toml")?;
/// let sc = hvdcflow::dynamics::Scenario::load("data/cigre_dcs3_pfc_step.toml", &grid)?;
/// let sim = hvdcflow::dynamics::simulate(&grid, &sc, &hvdcflow::SolveOptions::default(), &mut |_| {})?;
/// println!("{}", sim.to_csv());
/// # Ok::<(), Box<dyn std::error::Error>>(())
/// ```
pub fn simulate(
    grid: &Grid,
    scenario: &Scenario,
    options: &SolveOptions,
    progress: &mut dyn FnMut(f64),
) -> Result<Simulation, DynamicsError> {
    let flows0 = flows_at(grid, options, &[], 0.0)?;
    let mut model = AveragedModel::new(grid, &flows0)?;
    let mut x = model.initial_state().to_vec();
    let mut dx = vec![0.0; x.len()];
    model.rhs(0.0, &x, &mut dx);
    let initial_derivative = dx.iter().fold(0.0f64, |m, d| m.max(d.abs()));

    let columns = columns(grid, &model.outputs(&x));
    let mut sim = Simulation {
        columns,
        t_s: Vec::new(),
        rows: Vec::new(),
        log: Vec::new(),
        steps: 0,
        initial_derivative,
        final_state: Vec::new(),
    };
    // The secondary layer's grid, as the events leave it, and its set-points.
    let mut sec_grid = grid.clone();
    let mut set_points: Vec<(Target, f64)> = Vec::new();
    let mut queue: Vec<(f64, usize, Action)> = Vec::new();
    let mut seq = 0usize;
    let mut push = |queue: &mut Vec<(f64, usize, Action)>, t: f64, a: Action| {
        queue.push((t, seq, a));
        seq += 1;
    };
    for (k, e) in scenario.events.iter().enumerate() {
        push(&mut queue, e.t_s, Action::Event(k));
    }
    if scenario.period_s > 0.0 {
        let mut k = 1usize;
        while (k as f64) * scenario.period_s < scenario.t_end_s {
            push(&mut queue, k as f64 * scenario.period_s, Action::Run);
            k += 1;
        }
    }
    let mut sampler = Sampler {
        dt: scenario.output_step_s,
        next: 0,
        t_end: scenario.t_end_s,
    };
    {
        let x_start = x.clone();
        let m = &model;
        let mut out = |tk: f64, xs: &[f64]| {
            sim.t_s.push(tk);
            sim.rows.push(row(grid, &m.outputs(xs)));
        };
        sampler.emit_upto(0.0, &mut out, &|_| x_start.clone());
    }
    let mut t = 0.0;
    loop {
        queue.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
        let t_next = queue
            .first()
            .map_or(scenario.t_end_s, |q| q.0.min(scenario.t_end_s));
        if t_next > t {
            let tol = (scenario.method, scenario.rtol, scenario.atol);
            let (mut t_s, mut rows) = (std::mem::take(&mut sim.t_s), std::mem::take(&mut sim.rows));
            let m = &model;
            let mut out = |tk: f64, xs: &[f64]| {
                t_s.push(tk);
                rows.push(row(grid, &m.outputs(xs)));
            };
            let steps = integrate(&model, tol, t, t_next, &mut x, &mut sampler, &mut out, progress);
            sim.t_s = t_s;
            sim.rows = rows;
            sim.steps += steps?;
            t = t_next;
        }
        if t >= scenario.t_end_s {
            break;
        }
        let (_, _, action) = queue.remove(0);
        match action {
            Action::Event(k) => {
                let e = &scenario.events[k];
                match &e.kind {
                    EventKind::Step(set) => {
                        for &(target, value) in set {
                            model.apply_local(grid, target, value, None, t)?;
                            record(&mut set_points, target, value);
                        }
                        sim.log.push((t, format!("step: {}", describe(grid, set))));
                    }
                    EventKind::Ramp { set, duration_s } => {
                        for &(target, value) in set {
                            model.apply_local(grid, target, value, Some((t, t + duration_s)), t)?;
                            record(&mut set_points, target, value);
                        }
                        sim.log
                            .push((t, format!("ramp over {duration_s} s: {}", describe(grid, set))));
                    }
                    EventKind::Dispatch(set) => {
                        for &(target, value) in set {
                            record(&mut set_points, target, value);
                        }
                        sim.log.push((
                            t,
                            format!("secondary layer: power flow{}", with_set_points(grid, set)),
                        ));
                        push(&mut queue, t, Action::Run);
                    }
                    EventKind::Trip(l) => {
                        model.trip(*l, &mut x);
                        let l = *l;
                        sec_grid = sec_grid.edit(|g| g.lines[l.0].in_service = false).map_err(|e| {
                            DynamicsError::Unsupported {
                                element: grid.line(l).id.clone(),
                                reason: format!("its trip leaves a grid that does not validate: {e}"),
                            }
                        })?;
                        sim.log.push((t, format!("line {} trips", grid.line(l).id)));
                    }
                    EventKind::Mode(p, on) => {
                        model.set_mode(*p, *on);
                        let (p, on) = (*p, *on);
                        let target = model.pfc_target_mw(grid, p);
                        sec_grid = sec_grid
                            .edit(|g| {
                                g.pfcs[p.0].mode = if on {
                                    PfcMode::Power { p_target_mw: target }
                                } else {
                                    g.pfcs[p.0].n_h = 0.0;
                                    PfcMode::Blocked
                                };
                            })
                            .map_err(|e| DynamicsError::Unsupported {
                                element: grid.pfc(p).id.clone(),
                                reason: format!("its mode change leaves a grid that does not validate: {e}"),
                            })?;
                        set_points
                            .retain(|(target, _)| !matches!(target, Target::PfcTarget(q, _) if *q == p));
                        let word = if on { "power-flow control" } else { "blocked" };
                        sim.log.push((t, format!("pfc {} {word}", grid.pfc(p).id)));
                    }
                }
            }
            Action::Run => {
                let flows = flows_at(&sec_grid, options, &set_points, t)?;
                push(&mut queue, t + scenario.delay_s, Action::Apply(Box::new(flows)));
            }
            Action::Apply(flows) => {
                model.dispatch(&flows);
                sim.log.push((t, "secondary layer: references dispatched".into()));
            }
        }
    }
    sim.final_state = x;
    Ok(sim)
}

/// Keeps the latest value of each set-point (one per quantity and element, whatever its unit).
fn record(set_points: &mut Vec<(Target, f64)>, target: Target, value: f64) {
    set_points.retain(|(old, _)| old.quantity() != target.quantity());
    set_points.push((target, value));
}

/// `" at <set-points>"`, or nothing when there are none.
fn with_set_points(grid: &Grid, set: &[(Target, f64)]) -> String {
    if set.is_empty() {
        String::new()
    } else {
        format!(" at {}", describe(grid, set))
    }
}

/// The set-points of an event as the scenario names them: `Bb-D1.p_pu = 1`.
fn describe(grid: &Grid, set: &[(Target, f64)]) -> String {
    set.iter()
        .map(|(t, v)| format!("{} = {v}", t.column(grid)))
        .collect::<Vec<_>>()
        .join(", ")
}

/// The power flow of `grid` with the set-points `set` (values in their targets' units), as the
/// secondary layer (and the model's initial state) solves it.
pub(crate) fn flows_at(
    grid: &Grid,
    options: &SolveOptions,
    set: &[(Target, f64)],
    t_s: f64,
) -> Result<Flows, DynamicsError> {
    let mut prepared = Prepared::new(grid, options);
    for sp in set.iter().filter_map(|&(t, v)| t.set_point(v)) {
        prepared.apply(&sp).map_err(|e| DynamicsError::Scenario {
            file: "scenario".into(),
            line: None,
            message: format!("at t = {t_s} s: {e}"),
        })?;
    }
    let sol = prepared
        .solve()
        .map_err(|f| DynamicsError::PowerFlow { t_s, source: f.error })?;
    Ok(sol.flows().clone())
}

/// The output columns (see [`Simulation::columns`]).
fn columns(grid: &Grid, o: &Outputs) -> Vec<String> {
    let mut c = Vec::new();
    for b in grid.buses() {
        c.push(format!("{}.v_pu", b.id));
        c.push(format!("{}.p_mw", b.id));
    }
    for (l, _) in &o.line_p_from_pu {
        c.push(format!("{}.p_from_mw", grid.line(*l).id));
        c.push(format!("{}.p_to_mw", grid.line(*l).id));
    }
    for (p, _) in &o.pfc_n_h {
        let id = &grid.pfc(*p).id;
        for q in ["n_h", "p_mw", "p_ref_mw", "converter_mw"] {
            c.push(format!("{id}.{q}"));
        }
    }
    c
}

/// One row of outputs in engineering units, in [`columns`]'s order.
fn row(grid: &Grid, o: &Outputs) -> Vec<f64> {
    let b = grid.bases();
    let mut r = Vec::new();
    for k in 0..o.v_pu.len() {
        r.push(o.v_pu[k]);
        r.push(b.p_to_mw(o.p_pu[k]));
    }
    for (f, t) in o.line_p_from_pu.iter().zip(&o.line_p_to_pu) {
        r.push(b.p_to_mw(f.1));
        r.push(b.p_to_mw(t.1));
    }
    for k in 0..o.pfc_n_h.len() {
        r.push(o.pfc_n_h[k].1);
        r.push(b.p_to_mw(o.pfc_p_pu[k].1));
        r.push(b.p_to_mw(o.pfc_p_ref_pu[k].1));
        r.push(b.p_to_mw(o.pfc_converter_pu[k].1));
    }
    r
}

/// Output sampling at `k·dt`.
struct Sampler {
    dt: f64,
    next: usize,
    t_end: f64,
}

impl Sampler {
    fn time(&self, k: usize) -> f64 {
        (k as f64 * self.dt).min(self.t_end)
    }

    /// Emits every sample with time ≤ `t` (`state(t_k)` gives the state there) to `out`.
    fn emit_upto(&mut self, t: f64, out: &mut dyn FnMut(f64, &[f64]), state: &dyn Fn(f64) -> Vec<f64>) {
        loop {
            let tk = self.time(self.next);
            let last = self.next > 0 && self.time(self.next - 1) >= self.t_end;
            if last || tk > t + 1e-12 * self.t_end.max(1.0) {
                return;
            }
            let x = state(tk);
            out(tk, &x);
            self.next += 1;
        }
    }
}

/// The states of `model` from `x_start` at `t = 0` sampled every `dt_s` up to `t_end_s`, with no
/// event (the small-signal checks run it from a perturbed equilibrium).
pub fn trajectory(
    model: &AveragedModel,
    x_start: &[f64],
    t_end_s: f64,
    dt_s: f64,
    method: Method,
    rtol: f64,
    atol: f64,
) -> Result<Vec<(f64, Vec<f64>)>, DynamicsError> {
    let mut x = x_start.to_vec();
    let mut sampler = Sampler {
        dt: dt_s,
        next: 0,
        t_end: t_end_s,
    };
    let mut samples = Vec::new();
    let mut out = |t: f64, xs: &[f64]| samples.push((t, xs.to_vec()));
    sampler.emit_upto(0.0, &mut out, &|_| x_start.to_vec());
    integrate(
        model,
        (method, rtol, atol),
        0.0,
        t_end_s,
        &mut x,
        &mut sampler,
        &mut out,
        &mut |_| {},
    )?;
    Ok(samples)
}

/// The integrator's error at `t_s`.
fn fail(t_s: f64, e: &dyn std::fmt::Display) -> DynamicsError {
    DynamicsError::Integration {
        t_s,
        message: e.to_string(),
    }
}

/// Integrates `model` from `t0` to `t1` with `(method, rtol, atol)`, starting at `x` (left at the
/// end state), handing the samples to `out`; returns the steps.
#[allow(clippy::too_many_arguments)]
fn integrate(
    model: &AveragedModel,
    (method, rtol, atol): (Method, f64, f64),
    t0: f64,
    t1: f64,
    x: &mut Vec<f64>,
    sampler: &mut Sampler,
    out: &mut dyn FnMut(f64, &[f64]),
    progress: &mut dyn FnMut(f64),
) -> Result<usize, DynamicsError> {
    let n = x.len();
    let x0 = x.clone();
    let problem = OdeBuilder::<M>::new()
        .t0(t0)
        .rtol(rtol)
        .atol(vec![atol; n])
        .rhs_implicit(
            |y: &[f64], _p: &[f64], t: f64, dy: &mut [f64]| model.rhs(t, y, dy),
            |y: &[f64], _p: &[f64], t: f64, v: &[f64], out: &mut [f64]| model.jacobian_times(t, y, v, out),
        )
        .init(
            move |_p: &[f64], _t: f64, y: &mut [f64]| y.copy_from_slice(&x0),
            n,
        )
        .build()
        .map_err(|e| fail(t0, &e))?;
    #[allow(clippy::too_many_arguments)]
    fn run<'a, Eqn, S>(
        mut solver: S,
        model: &AveragedModel,
        t0: f64,
        t1: f64,
        x: &mut Vec<f64>,
        sampler: &mut Sampler,
        out: &mut dyn FnMut(f64, &[f64]),
        progress: &mut dyn FnMut(f64),
    ) -> Result<usize, DynamicsError>
    where
        Eqn: OdeEquationsImplicit<T = f64, V = diffsol::NalgebraVec<f64>> + 'a,
        S: OdeSolverMethod<'a, Eqn>,
    {
        solver.set_stop_time(t1).map_err(|e| fail(t0, &e))?;
        *solver.config_mut().as_base_mut().maximum_number_timesteps = MAX_STEPS_PER_SEGMENT;
        let n = x.len();
        let mut steps = 0usize;
        loop {
            let reason = solver.step().map_err(|e| fail(solver.state().t, &e))?;
            steps += 1;
            let t = solver.state().t;
            let y: Vec<f64> = (0..n).map(|i| solver.state().y[i]).collect();
            model.check(t, &y)?;
            let done = matches!(reason, OdeSolverStopReason::TstopReached);
            {
                let state = |tk: f64| -> Vec<f64> {
                    if done && (tk - t).abs() <= 1e-12 * t.abs().max(1.0) {
                        return y.clone();
                    }
                    match solver.interpolate(tk) {
                        Ok(v) => (0..n).map(|i| v[i]).collect(),
                        Err(_) => y.clone(),
                    }
                };
                sampler.emit_upto(t, out, &state);
            }
            if steps % 500 == 0 {
                progress(t);
            }
            if done {
                *x = y;
                progress(t);
                return Ok(steps);
            }
        }
    }
    match method {
        Method::Bdf => {
            let solver = problem.bdf::<Ls>().map_err(|e| fail(t0, &e))?;
            run(solver, model, t0, t1, x, sampler, out, progress)
        }
        Method::TrBdf2 => {
            let solver = problem.tr_bdf2::<Ls>().map_err(|e| fail(t0, &e))?;
            run(solver, model, t0, t1, x, sampler, out, progress)
        }
        Method::Esdirk34 => {
            let solver = problem.esdirk34::<Ls>().map_err(|e| fail(t0, &e))?;
            run(solver, model, t0, t1, x, sampler, out, progress)
        }
    }
}
