//! Solver settings.

/// Which factorization solves the Newton step.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum SolverKind {
    /// Dense LU up to [`DENSE_MAX_UNKNOWNS`] unknowns, sparse above (measured crossover).
    #[default]
    Auto,
    /// Dense LU with partial pivoting (O(m²) memory, O(m³) time).
    Dense,
    /// Sparse LDLᵀ ([`crate::linalg::SparseLdlt`]) or faer's sparse LU, with faer's
    /// fill-reducing orderings, analyzed once per problem.
    Sparse,
}

/// Largest number of unknowns for which [`SolverKind::Auto`] picks the dense LU.
pub const DENSE_MAX_UNKNOWNS: usize = 12;

/// Solver settings.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SolveOptions {
    /// Converged when every equation's mismatch is below this, pu power. Default 1e-10.
    ///
    /// An equation whose mismatch is below its own round-off floor (2 ε times the size of the
    /// terms it sums) also counts as converged, provided that floor is at most
    /// [`crate::equations::ROUNDOFF_FLOOR_MAX_PU`]: with very small resistances (large
    /// conductances) a fixed tolerance can be below what double precision can resolve.
    pub tolerance_pu: f64,
    /// Newton iterations allowed. Default 20.
    pub max_iterations: usize,
    /// Factorization. Default [`SolverKind::Auto`].
    pub solver: SolverKind,
    /// A target beyond a converter's limits (PFC `n_h_min`/`n_h_max`/`rating_mw`, DC/DC
    /// `ratio_min`/`ratio_max`) is an error when true; by default the limit driver
    /// ([`crate::solve::limits`]) holds the converter at the binding limit and its target is
    /// reported as not met, like a PV bus at its reactive limit.
    pub strict_limits: bool,
}

impl Default for SolveOptions {
    fn default() -> Self {
        SolveOptions {
            tolerance_pu: 1e-10,
            max_iterations: 20,
            solver: SolverKind::Auto,
            strict_limits: false,
        }
    }
}
