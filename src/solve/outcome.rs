//! What a Newton run ends with: the stop reason, the last state and the history (argmin's habit:
//! running out of iterations is a termination with its last state, not a bare error).

use crate::model::ids::{BusIx, Converter, LineIx};

/// Why the iteration stopped.
#[derive(Debug, Clone, PartialEq)]
#[non_exhaustive]
pub enum Termination {
    /// Largest mismatch below the tolerance.
    Converged,
    /// Iteration limit reached.
    MaxIterations,
    /// The iterate left the domain (non-finite, non-positive voltage, `1 + n ≤ 0`).
    Diverged {
        /// What happened.
        reason: Divergence,
    },
    /// The Jacobian had no pivot for this column (see [`crate::equations::Layout::unknowns`]).
    SingularJacobian {
        /// Column index.
        column: usize,
    },
    /// A converter whose ratio is an unknown needs a ratio beyond its limits (at the solution, or
    /// where the iteration failed).
    TargetOutOfReach {
        /// The converter.
        converter: Converter,
    },
    /// An equation could not be brought below the tolerance because its round-off floor is above
    /// [`crate::equations::ROUNDOFF_FLOOR_MAX_PU`]: the line named has so small a resistance, next
    /// to the grid's other lines, that double precision cannot resolve its current.
    IllConditioned {
        /// The equation (row).
        row: usize,
        /// The line with the largest conductance in that equation.
        line: Option<LineIx>,
        /// The equation's round-off floor, pu.
        floor_pu: f64,
        /// Its mismatch, pu.
        mismatch_pu: f64,
    },
}

/// How an iterate left the domain of the power flow equations.
#[derive(Debug, Clone, Copy, PartialEq)]
#[non_exhaustive]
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
    /// A ratio left `1 + n > 0` or became non-finite.
    Ratio {
        /// The converter.
        converter: Converter,
        /// Its value `n`.
        value: f64,
    },
    /// No step along the Newton direction, down to 2⁻¹² of it, reduced the mismatch.
    NoDescent,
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
    /// All PFC ratios `n_H` at the last iterate, by PFC index.
    pub n_h: Vec<f64>,
    /// All DC/DC converters' per-unit `n` at the last iterate (`1 + n = ratio · V_base,in /
    /// V_base,out`), by DC/DC index.
    pub dcdc_n: Vec<f64>,
    /// Row of the largest mismatch at the last iterate (see [`crate::equations::Layout::equations`]).
    pub worst_row: Option<usize>,
    /// Restarts from a moved ratio start after a singular start (0 or 1).
    pub restarts: usize,
    /// Numeric factorizations of the Jacobian (fewer than `iterations` when chord steps reused one).
    pub factorizations: usize,
    /// First factorizations replaced by the workspace's kept reference corrected for a few rows
    /// ([`crate::Problem::keep_reference`]; 0 or 1 per run).
    pub reference_updates: usize,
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

    /// The ratio `n` of a converter at the last iterate.
    pub fn ratio(&self, c: Converter) -> f64 {
        match c {
            Converter::Pfc(p) => self.n_h.get(p.0).copied().unwrap_or(f64::NAN),
            Converter::Dcdc(d) => self.dcdc_n.get(d.0).copied().unwrap_or(f64::NAN),
        }
    }

    pub(crate) fn empty() -> Outcome {
        Outcome {
            termination: Termination::MaxIterations,
            iterations: 0,
            mismatch_history: Vec::new(),
            x: Vec::new(),
            v_pu: Vec::new(),
            n_h: Vec::new(),
            dcdc_n: Vec::new(),
            worst_row: None,
            restarts: 0,
            factorizations: 0,
            reference_updates: 0,
        }
    }
}
