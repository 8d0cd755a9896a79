//! Sensitivities on the solve's own factorization: tangent solves `J⁻¹ b` and adjoint solves
//! `J⁻ᵀ b` with the Jacobian factored at a solved state, and the derivative `∂F/∂u` of the residual
//! with respect to a set-point `u`. The state's derivative is `dx/du = −J⁻¹ ∂F/∂u` (implicit
//! function theorem); the gradient of any function `f(x, u)` of the state is
//! `df/du = ∂f/∂u − λᵀ ∂F/∂u` with the adjoint `λ = J⁻ᵀ ∂f/∂x` — one solve for every set-point at
//! once, which is what an optimiser needs.
//!
//! ```
//! use hvdcflow::solve::sensitivity::{Parameter, Sensitivity};
//! let grid = hvdcflow::parse_case(include_str!("../../data/cigre_dcs3.toml"), "dcs3")?;
//! let problem = hvdcflow::Problem::from_network(hvdcflow::Network::from_grid(&grid));
//! let out = problem.solve(&hvdcflow::SolveOptions::default());
//! let mut s = Sensitivity::new(&problem, &out.x).expect("a regular Jacobian");
//! let pfc = grid.pfc_index("SPDC-1").unwrap();
//! // dn_H/dP*: the ratio's response to the PFC's power target, against a re-solve 1e-6 pu away.
//! let dx = s.state_derivative(Parameter::PfcTarget(pfc));
//! let col = problem.ratio_column(hvdcflow::Converter::Pfc(pfc)).unwrap();
//! let mut moved = problem.clone();
//! moved.set_pfc_target(pfc, 0.5 + 1e-6)?;
//! let out2 = moved.solve(&hvdcflow::SolveOptions::default());
//! let fd = (out2.x[col] - out.x[col]) / 1e-6;
//! assert!((dx[col] - fd).abs() < 1e-4 * fd.abs(), "{} vs {fd}", dx[col]);
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```

use crate::equations::Equation;
use crate::model::ids::{BusIx, DcdcIx, PfcIx};
use crate::network::PuBus;
use crate::solve::newton::Workspace;
use crate::solve::options::SolverKind;
use crate::solve::problem::Problem;

/// A set-point whose influence on the state is asked for, in per unit.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[non_exhaustive]
pub enum Parameter {
    /// A P bus's injection, pu.
    BusP(BusIx),
    /// A droop bus's `P_set`, pu.
    DroopP(BusIx),
    /// A PFC's power or current target, pu.
    PfcTarget(PfcIx),
    /// A DC/DC converter's power set-point, pu.
    DcdcPower(DcdcIx),
}

/// The Jacobian of a problem factored at one state, for tangent and adjoint solves.
#[derive(Debug)]
pub struct Sensitivity<'p> {
    problem: &'p Problem,
    ws: Workspace,
}

impl<'p> Sensitivity<'p> {
    /// Factors the Jacobian of `problem` at `x` (a solved state). Errors with the column that has
    /// no pivot (a singular Jacobian).
    pub fn new(problem: &'p Problem, x: &[f64]) -> Result<Self, usize> {
        let mut ws = problem.workspace(SolverKind::Auto);
        problem.factor_at(&mut ws, x)?;
        Ok(Sensitivity { problem, ws })
    }

    /// As [`Sensitivity::new`], in a workspace already analyzed for the problem.
    pub fn in_workspace(problem: &'p Problem, mut ws: Workspace, x: &[f64]) -> Result<Self, usize> {
        problem.factor_at(&mut ws, x)?;
        Ok(Sensitivity { problem, ws })
    }

    /// Overwrites `b` with `J⁻¹ b`.
    pub fn tangent(&mut self, b: &mut [f64]) {
        self.ws.solve_tangent(b);
    }

    /// Overwrites `b` with `J⁻ᵀ b`.
    pub fn adjoint(&mut self, b: &mut [f64]) {
        self.ws.solve_adjoint(b);
    }

    /// Overwrites the `k` right-hand sides stored one after the other in `b` (column-major,
    /// `b.len() = k · dim`) with `J⁻¹ b`, in one blocked pass through the factors (faster per
    /// right-hand side than `k` calls of [`Self::tangent`] on the sparse path).
    pub fn tangent_many(&mut self, b: &mut [f64], k: usize) {
        self.ws.solve_tangent_many(b, k);
    }

    /// As [`Self::tangent_many`] with `J⁻ᵀ`.
    pub fn adjoint_many(&mut self, b: &mut [f64], k: usize) {
        self.ws.solve_adjoint_many(b, k);
    }

    /// The problem whose Jacobian is factored.
    pub fn problem(&self) -> &'p Problem {
        self.problem
    }

    /// `∂F/∂u` as `(row, value)` pairs: the rows where the set-point enters the residual.
    pub fn residual_derivative(&self, u: Parameter) -> Vec<(usize, f64)> {
        let layout = self.problem.layout();
        let net = self.problem.network();
        // A scheduled injection P_b enters F as −P_b in its group's balance and in the throughput
        // row of every DC/DC converter with b beyond it (times its sign).
        let injection = |b: BusIx| {
            let mut rows = Vec::new();
            for (r, eq) in layout.equations.iter().enumerate() {
                match *eq {
                    Equation::Balance(g) if g == layout.group_of[b.0] => rows.push((r, -1.0)),
                    Equation::Throughput(d) if layout.beyond[d.0].contains(&b) => {
                        rows.push((r, -layout.throughput_sign[d.0]))
                    }
                    _ => {}
                }
            }
            rows
        };
        match u {
            Parameter::BusP(b) if matches!(net.buses[b.0], PuBus::P { .. }) => injection(b),
            Parameter::DroopP(b) if matches!(net.buses[b.0], PuBus::Droop { .. }) => injection(b),
            Parameter::PfcTarget(p) => layout
                .equations
                .iter()
                .position(|e| *e == Equation::Control(p))
                .map(|r| vec![(r, -1.0)])
                .unwrap_or_default(),
            Parameter::DcdcPower(d) => layout
                .equations
                .iter()
                .position(|e| *e == Equation::Throughput(d))
                .map(|r| vec![(r, -1.0)])
                .unwrap_or_default(),
            _ => Vec::new(),
        }
    }

    /// `dx/du = −J⁻¹ ∂F/∂u`, by unknown.
    pub fn state_derivative(&mut self, u: Parameter) -> Vec<f64> {
        let mut b = vec![0.0; self.problem.dim()];
        for (r, v) in self.residual_derivative(u) {
            b[r] -= v;
        }
        self.tangent(&mut b);
        b
    }
}
