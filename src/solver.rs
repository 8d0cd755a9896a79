//! Newton–Raphson DC power flow with SPDC-PFCs in the Jacobian: pure numerics on a [`Network`].
//!
//! # Formulation
//!
//! Unknowns `x` and equations `F(x) = 0` are laid out by [`Layout`] (see [`crate::pfc`]):
//! the root voltage of every bus group without a slack, and `n_H` of every PFC in power mode.
//! From `x` the solver forms the ratios `n_e`, all bus voltages `V_b = V_root · m_b(n)` and
//!
//! ```text
//! P_b = V_b · Σ_j G_bj · V_j                                         (eq. 7)
//! F_group = Σ_{b ∈ group} (P_b − P_b^sched(V_b))                     (eqs. 10, 17)
//! F_pfc   = −[V_a·(V_a − V_o)·g + V_a²·g_sh/2] − P*                  (eqs. 16, 20, 23)
//! ```
//!
//! with `a` the measuring end of the controlled line, `o` its other end, and
//! `P_b^sched = P_set − (V_b − V_set)/k` for a droop bus. The Jacobian `J = ∂F/∂x` follows from the
//! chain rule `J = (∂F/∂V) · (∂V/∂x)` with
//!
//! ```text
//! ∂P_b/∂V_c      = δ_bc · Σ_j G_bj V_j + V_b · G_bc                  (eq. 14, up to sign)
//! ∂V_c/∂V_root   = m_c                   (c in the root's group, else 0)
//! ∂V_c/∂n_e      = ±V_c / (1 + n_e)      (e on the path to c, +1 from input to output)   (eqs. 21–22)
//! ∂F_pfc/∂V_a    = −(2·V_a·(g + g_sh/2) − V_o·g),   ∂F_pfc/∂V_o = V_a·g
//! ```
//!
//! The paper's eq. 22 is the special case of one PFC whose input is the line end:
//! `∂V_i/∂n_H = −V_k / (1 + n_H)²`. Each step solves `J · Δx = −F` (eq. 12) and sets
//! `x ← x + Δx` (eq. 11). The paper writes `J = −∂P/∂V` (eq. 13) together with `ΔP = P* − P`
//! (eq. 10), whose product steps the wrong way, and `ΔP_ij = P_ij − P*` (eq. 20); we use the
//! consistent pair `F = P − P*`, `J = ∂F/∂x`, which gives the same iterates as a correct reading.
//!
//! # Termination
//!
//! Converged when the largest `|F|` (pu power) is below [`SolveOptions::tolerance_pu`] at a flat
//! start (`V = 1` pu, `n_H` as given). The [`Outcome`] keeps the stop reason, the last state and
//! the mismatch history, whatever the reason.

use nalgebra::DMatrix;

use crate::linalg::{DenseLu, LinearSolver};
use crate::network::{BusIx, Network, PfcIx, PuPfcControl};
use crate::pfc::{Equation, Layout, Unknown};

/// Solver settings.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SolveOptions {
    /// Converged when every equation's mismatch is below this, pu power. Default 1e-10.
    ///
    /// An equation whose mismatch is below its own round-off floor (64 ε times the size of the
    /// terms it sums) also counts as converged: with very small resistances (large conductances)
    /// a fixed tolerance can be below what double precision can resolve.
    pub tolerance_pu: f64,
    /// Newton iterations allowed. Default 20.
    pub max_iterations: usize,
}

impl Default for SolveOptions {
    fn default() -> Self {
        SolveOptions {
            tolerance_pu: 1e-10,
            max_iterations: 20,
        }
    }
}

/// Why the iteration stopped.
#[derive(Debug, Clone, PartialEq)]
pub enum Termination {
    /// Largest mismatch below the tolerance.
    Converged,
    /// Iteration limit reached.
    MaxIterations,
    /// The iterate left the domain (non-finite, non-positive voltage, `1 + n_H ≤ 0`).
    Diverged {
        /// What happened.
        reason: Divergence,
    },
    /// The Jacobian had no pivot for this column (see [`Layout::unknowns`]).
    SingularJacobian {
        /// Column index.
        column: usize,
    },
    /// A PFC in power mode needs `|n_H|` beyond its limit (at the solution, or where the iteration
    /// failed).
    TargetOutOfReach {
        /// The PFC.
        pfc: PfcIx,
    },
}

/// How an iterate left the domain of the power flow equations.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Divergence {
    /// The mismatch became infinite or NaN.
    NonFiniteMismatch,
    /// A group root voltage became non-positive or non-finite.
    Voltage {
        /// The bus.
        bus: BusIx,
        /// Its value, pu.
        value: f64,
    },
    /// A ratio left `1 + n_H > 0` or became non-finite.
    Ratio {
        /// The PFC.
        pfc: PfcIx,
        /// Its value.
        value: f64,
    },
}

/// The result of a Newton run: stop reason, last state and history.
#[derive(Debug, Clone, PartialEq)]
pub struct Outcome {
    /// Why it stopped.
    pub termination: Termination,
    /// Newton steps taken.
    pub iterations: usize,
    /// Largest mismatch (pu) at each iterate, starting with the initial guess.
    pub mismatch_history: Vec<f64>,
    /// The last unknown vector.
    pub x: Vec<f64>,
    /// All bus voltages at the last iterate, pu, by bus index.
    pub v_pu: Vec<f64>,
    /// All PFC ratios at the last iterate, by PFC index.
    pub n_h: Vec<f64>,
}

impl Outcome {
    /// Largest mismatch at the last evaluated iterate, pu.
    pub fn max_mismatch_pu(&self) -> f64 {
        self.mismatch_history.last().copied().unwrap_or(f64::NAN)
    }

    /// True when converged.
    pub fn converged(&self) -> bool {
        self.termination == Termination::Converged
    }
}

/// Multiple of machine epsilon below which a mismatch, relative to the size of its terms, is
/// round-off (see [`SolveOptions::tolerance_pu`]).
const ROUNDOFF: f64 = 64.0 * f64::EPSILON;

/// `x` does not have one entry per unknown.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
#[error("the vector has {got} entries, the problem has {expected} unknowns")]
pub struct DimensionMismatch {
    /// Number of unknowns.
    pub expected: usize,
    /// Length given.
    pub got: usize,
}

/// Scratch space for one problem size; reused across iterations so that the loop does not allocate.
#[derive(Debug, Clone)]
struct Workspace {
    n_h: Vec<f64>,
    v: Vec<f64>,
    m: Vec<f64>,
    gv: Vec<f64>,
    f: Vec<f64>,
    arow: Vec<f64>,
    j: DMatrix<f64>,
    lu: DenseLu,
}

/// The power flow problem of one network: residual and analytic Jacobian over the unknowns.
#[derive(Debug, Clone)]
pub struct Problem<'a> {
    net: &'a Network,
    layout: Layout,
    /// `Σ_j |G_bj|` per bus, for the round-off floor of the mismatch.
    row_abs: Vec<f64>,
}

impl<'a> Problem<'a> {
    /// Lays out the unknowns and equations of `net`.
    pub fn new(net: &'a Network) -> Self {
        Problem {
            net,
            layout: Layout::new(net),
            row_abs: (0..net.n_bus())
                .map(|b| net.g.column(b).iter().map(|x| x.abs()).sum())
                .collect(),
        }
    }

    /// The layout (unknowns, equations, groups).
    pub fn layout(&self) -> &Layout {
        &self.layout
    }

    /// The network.
    pub fn network(&self) -> &Network {
        self.net
    }

    /// Number of unknowns.
    pub fn dim(&self) -> usize {
        self.layout.dim()
    }

    /// Flat start: every root voltage 1 pu, every ratio at its initial value.
    pub fn initial_guess(&self) -> Vec<f64> {
        self.layout
            .unknowns
            .iter()
            .map(|u| match *u {
                Unknown::Voltage(_) => 1.0,
                Unknown::Ratio(e) => match self.net.pfcs[e.0].control {
                    PuPfcControl::Power { n_h_initial, .. } => n_h_initial,
                    _ => 0.0,
                },
            })
            .collect()
    }

    /// A fresh workspace for this problem.
    fn workspace(&self) -> Workspace {
        let (n, m) = (self.net.n_bus(), self.dim());
        Workspace {
            n_h: vec![0.0; self.net.pfcs.len()],
            v: vec![0.0; n],
            m: vec![0.0; n],
            gv: vec![0.0; n],
            f: vec![0.0; m],
            arow: vec![0.0; n],
            j: DMatrix::zeros(m, m),
            lu: DenseLu::default(),
        }
    }

    /// Ratios and voltages of all elements at `x` (into `ws.n_h`, `ws.m`, `ws.v`), then `G·V`.
    fn state(&self, x: &[f64], ws: &mut Workspace) {
        for (e, p) in self.net.pfcs.iter().enumerate() {
            ws.n_h[e] = match p.control {
                PuPfcControl::Blocked => 0.0,
                PuPfcControl::Fixed { n_h } => n_h,
                PuPfcControl::Power { .. } => self.layout.ratio_unknown[e].map_or(0.0, |j| x[j]),
            };
        }
        for g in &self.layout.groups {
            let v_root = g
                .fixed_v_pu
                .unwrap_or_else(|| g.voltage_unknown.map_or(1.0, |j| x[j]));
            for &b in &g.members {
                let m = self.layout.path[b.0].iter().fold(1.0, |acc, &(e, s)| {
                    let t = 1.0 + ws.n_h[e.0];
                    if s > 0.0 {
                        acc * t
                    } else {
                        acc / t
                    }
                });
                ws.m[b.0] = m;
                ws.v[b.0] = v_root * m;
            }
        }
        // G·V, column by column (G is stored column-major).
        ws.gv.iter_mut().for_each(|x| *x = 0.0);
        for (c, &vc) in ws.v.iter().enumerate() {
            if vc != 0.0 {
                for (r, &grc) in self.net.g.column(c).iter().enumerate() {
                    ws.gv[r] += grc * vc;
                }
            }
        }
    }

    /// Residual at `x` into `ws.f`. Requires [`Self::state`]. Returns the largest `|F_r|` and
    /// whether every equation is converged: `|F_r| ≤ max(tol, ROUNDOFF · scale_r)`, where
    /// `scale_r` bounds the magnitude of the terms that make up `F_r`: `Σ |V_b|·Σ_j |G_bj|·|V|_max
    /// plus |P_sched|` for a balance, `|V_a|·(|V_a| + |V_o|)·g + g_sh·V_a²/2 + |P*|` for a control
    /// row. Below that floor a mismatch is round-off, which very small resistances (large `G`)
    /// push above a fixed tolerance.
    fn residual_from_state(&self, ws: &mut Workspace, tol: f64) -> (f64, bool) {
        let mut worst = 0.0_f64;
        let mut converged = true;
        let v_max = ws.v.iter().fold(0.0_f64, |m, v| m.max(v.abs()));
        for (r, eq) in self.layout.equations.iter().enumerate() {
            let (f, scale) = match *eq {
                Equation::Balance(gi) => {
                    self.layout.groups[gi]
                        .members
                        .iter()
                        .fold((0.0, 0.0), |(f, scale), &b| {
                            let (v, sched) = (ws.v[b.0], self.net.buses[b.0].scheduled(ws.v[b.0]).0);
                            (
                                f + v * ws.gv[b.0] - sched,
                                scale + v.abs() * self.row_abs[b.0] * v_max + sched.abs(),
                            )
                        })
                }
                Equation::Control(e) => {
                    let (line, at, target) = self.control(e);
                    let l = &self.net.lines[line];
                    let o = if l.from.0 == at { l.to.0 } else { l.from.0 };
                    let (va, vo) = (ws.v[at], ws.v[o]);
                    let scale = va.abs() * (va.abs() + vo.abs()) * l.g_series_pu
                        + 0.5 * l.g_shunt_pu * va * va
                        + target.abs();
                    (-l.p_into(va, vo) - target, scale)
                }
            };
            ws.f[r] = f;
            worst = if f.is_nan() { f64::NAN } else { worst.max(f.abs()) };
            converged &= f.abs() <= tol.max(ROUNDOFF * scale);
        }
        (worst, converged && !worst.is_nan())
    }

    fn control(&self, e: PfcIx) -> (usize, usize, f64) {
        match self.net.pfcs[e.0].control {
            PuPfcControl::Power {
                line, at, target_pu, ..
            } => (line.0, at.0, target_pu),
            _ => unreachable!("control equations exist only for PFCs in power mode"),
        }
    }

    /// Jacobian `∂F/∂x` into `ws.j`. Requires [`Self::state`].
    fn jacobian_from_state(&self, ws: &mut Workspace) {
        let g = &self.net.g;
        ws.j.fill(0.0);
        for (r, eq) in self.layout.equations.iter().enumerate() {
            // ∂F_r/∂V_c for every bus c.
            ws.arow.iter_mut().for_each(|a| *a = 0.0);
            match *eq {
                Equation::Balance(gi) => {
                    for &b in &self.layout.groups[gi].members {
                        let vb = ws.v[b.0];
                        // G is symmetric: row b of G is column b.
                        for (c, &gbc) in g.column(b.0).iter().enumerate() {
                            ws.arow[c] += vb * gbc;
                        }
                        ws.arow[b.0] += ws.gv[b.0] - self.net.buses[b.0].scheduled(vb).1;
                    }
                }
                Equation::Control(e) => {
                    let (line, at, _) = self.control(e);
                    let l = &self.net.lines[line];
                    let o = if l.from.0 == at { l.to.0 } else { l.from.0 };
                    let (va, vo) = (ws.v[at], ws.v[o]);
                    ws.arow[at] -= 2.0 * va * (l.g_series_pu + 0.5 * l.g_shunt_pu) - vo * l.g_series_pu;
                    ws.arow[o] += va * l.g_series_pu;
                }
            }
            // Chain rule through V_c = V_root · m_c(n).
            for c in 0..self.net.n_bus() {
                let a = ws.arow[c];
                if a == 0.0 {
                    continue;
                }
                if let Some(j) = self.layout.groups[self.layout.group_of[c]].voltage_unknown {
                    ws.j[(r, j)] += a * ws.m[c];
                }
                for &(e, s) in &self.layout.path[c] {
                    if let Some(j) = self.layout.ratio_unknown[e.0] {
                        ws.j[(r, j)] += a * s * ws.v[c] / (1.0 + ws.n_h[e.0]);
                    }
                }
            }
        }
    }

    fn check_dim(&self, x: &[f64]) -> Result<(), DimensionMismatch> {
        if x.len() == self.dim() {
            Ok(())
        } else {
            Err(DimensionMismatch {
                expected: self.dim(),
                got: x.len(),
            })
        }
    }

    /// The residual `F(x)` (allocates; for tests and inspection).
    pub fn residual(&self, x: &[f64]) -> Result<Vec<f64>, DimensionMismatch> {
        self.check_dim(x)?;
        let mut ws = self.workspace();
        self.state(x, &mut ws);
        self.residual_from_state(&mut ws, 0.0);
        Ok(ws.f)
    }

    /// The analytic Jacobian `∂F/∂x` at `x` (allocates; for tests and inspection).
    pub fn jacobian(&self, x: &[f64]) -> Result<DMatrix<f64>, DimensionMismatch> {
        self.check_dim(x)?;
        let mut ws = self.workspace();
        self.state(x, &mut ws);
        self.jacobian_from_state(&mut ws);
        Ok(ws.j)
    }

    /// Runs Newton–Raphson from the flat start.
    pub fn solve(&self, options: &SolveOptions) -> Outcome {
        let mut ws = self.workspace();
        let x = self.initial_guess();
        self.solve_from(x, options, &mut ws)
    }

    /// Runs Newton–Raphson from `x` (of length [`Self::dim`]) with a workspace of this problem.
    fn solve_from(&self, mut x: Vec<f64>, options: &SolveOptions, ws: &mut Workspace) -> Outcome {
        let mut history = Vec::with_capacity(options.max_iterations.min(64) + 1);
        let mut dx = vec![0.0; self.dim()];
        let mut iterations = 0;
        let termination = loop {
            self.state(&x, ws);
            let (worst, converged) = self.residual_from_state(ws, options.tolerance_pu);
            history.push(worst);
            if !worst.is_finite() {
                break Termination::Diverged {
                    reason: Divergence::NonFiniteMismatch,
                };
            }
            if converged {
                break Termination::Converged;
            }
            if iterations == options.max_iterations {
                break Termination::MaxIterations;
            }
            self.jacobian_from_state(ws);
            for (d, f) in dx.iter_mut().zip(&ws.f) {
                *d = -f;
            }
            if let Err(p) = ws.lu.solve_in_place(&mut ws.j, &mut dx) {
                break Termination::SingularJacobian { column: p.index };
            }
            for (xi, d) in x.iter_mut().zip(&dx) {
                *xi += d;
            }
            iterations += 1;
            if let Some(reason) = self.out_of_domain(&x) {
                self.state(&x, ws);
                break Termination::Diverged { reason };
            }
        };
        let termination = self.check_reach(termination, &x);
        Outcome {
            termination,
            iterations,
            mismatch_history: history,
            v_pu: ws.v.clone(),
            n_h: ws.n_h.clone(),
            x,
        }
    }

    fn out_of_domain(&self, x: &[f64]) -> Option<Divergence> {
        for (u, &value) in self.layout.unknowns.iter().zip(x) {
            match *u {
                Unknown::Voltage(bus) if !(value.is_finite() && value > 0.0) => {
                    return Some(Divergence::Voltage { bus, value });
                }
                Unknown::Ratio(pfc) if !(value.is_finite() && value > -1.0) => {
                    return Some(Divergence::Ratio { pfc, value });
                }
                _ => {}
            }
        }
        None
    }

    /// A power-mode PFC whose ratio ended beyond its limit turns the stop reason into
    /// [`Termination::TargetOutOfReach`]: a converged state it cannot realise, or a failure caused by
    /// driving the ratio away.
    fn check_reach(&self, termination: Termination, x: &[f64]) -> Termination {
        if matches!(termination, Termination::SingularJacobian { .. }) {
            return termination;
        }
        for (e, p) in self.net.pfcs.iter().enumerate() {
            if let Some(j) = self.layout.ratio_unknown[e] {
                let n = x[j];
                if n.is_finite() && n.abs() > p.n_h_max {
                    return Termination::TargetOutOfReach { pfc: PfcIx(e) };
                }
            }
        }
        termination
    }
}
