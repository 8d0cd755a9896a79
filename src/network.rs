//! The per-unit network: dense matrix indices, per-unit parameters and the conductance matrix
//! (eqs. 5–6). This is the one place where engineering units become per unit.
//!
//! Element ids do not appear here; [`BusIx`], [`LineIx`] and [`PfcIx`] are positions in the
//! [`Grid`]'s vectors, kept as distinct types so that a line index cannot be used as a bus index.

use nalgebra::DMatrix;

use crate::model::{BusKind, Grid, Line, PfcMode, Resistance};
use crate::units::Bases;

/// Matrix index of a bus (row/column of G).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct BusIx(pub usize);

/// Index of a line.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct LineIx(pub usize);

/// Index of a PFC.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct PfcIx(pub usize);

/// A bus's set-points in per unit.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum PuBus {
    /// Fixed voltage.
    Slack {
        /// V, pu.
        v_pu: f64,
    },
    /// Fixed injection.
    P {
        /// P, pu, into the grid.
        p_pu: f64,
    },
    /// `P = P_set − (V − V_set) / k`.
    Droop {
        /// V_set, pu.
        v_set_pu: f64,
        /// P_set, pu.
        p_set_pu: f64,
        /// k, pu/pu.
        k_pu: f64,
    },
}

impl PuBus {
    /// The scheduled injection at voltage `v` (slack: not defined, returns 0), and its derivative.
    pub fn scheduled(&self, v: f64) -> (f64, f64) {
        match *self {
            PuBus::Slack { .. } => (0.0, 0.0),
            PuBus::P { p_pu } => (p_pu, 0.0),
            PuBus::Droop {
                v_set_pu,
                p_set_pu,
                k_pu,
            } => (p_set_pu - (v - v_set_pu) / k_pu, -1.0 / k_pu),
        }
    }
}

/// A line in per unit: series conductance of all circuits, and shunt conductance (half at each end).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PuLine {
    /// From bus.
    pub from: BusIx,
    /// To bus.
    pub to: BusIx,
    /// `g = 1 / r_pu`, all circuits together.
    pub g_series_pu: f64,
    /// Total shunt conductance `g_sh`; `g_sh / 2` sits at each end (π model).
    pub g_shunt_pu: f64,
    /// Parallel circuits.
    pub circuits: u32,
}

impl PuLine {
    /// Power flowing from bus `a` into the line, with `a`, `b` its two end voltages:
    /// `P_a = V_a·(V_a − V_b)·g + V_a²·g_sh/2`.
    pub fn p_into(&self, v_a: f64, v_b: f64) -> f64 {
        v_a * (v_a - v_b) * self.g_series_pu + 0.5 * self.g_shunt_pu * v_a * v_a
    }
}

/// What a PFC does, in per unit.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum PuPfcControl {
    /// `n_H = 0`.
    Blocked,
    /// `n_H` fixed.
    Fixed {
        /// The ratio.
        n_h: f64,
    },
    /// `n_H` is an unknown; the power flowing out of `line` into bus `at` must equal `target_pu`.
    Power {
        /// Controlled line.
        line: LineIx,
        /// Measuring end (one of the line's buses).
        at: BusIx,
        /// Target, pu.
        target_pu: f64,
        /// Initial guess for `n_H`.
        n_h_initial: f64,
    },
}

/// A PFC in per unit: `V_output = (1 + n_H) · V_input`, lossless.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PuPfc {
    /// Shunt terminal.
    pub input: BusIx,
    /// Series terminal.
    pub output: BusIx,
    /// Mode.
    pub control: PuPfcControl,
    /// `|n_H|` limit.
    pub n_h_max: f64,
}

/// The per-unit network and its conductance matrix.
///
/// Build it with [`Network::from_grid`]. The fields are public for inspection and numerical
/// experiments; a network changed by hand must keep every index in range and `g` consistent with
/// `lines` (see [`conductance_matrix`]), or the solver may index out of bounds.
#[derive(Debug, Clone, PartialEq)]
pub struct Network {
    /// Bases used for the conversion.
    pub bases: Bases,
    /// Buses, by [`BusIx`].
    pub buses: Vec<PuBus>,
    /// Lines, by [`LineIx`].
    pub lines: Vec<PuLine>,
    /// PFCs, by [`PfcIx`].
    pub pfcs: Vec<PuPfc>,
    /// Conductance matrix G (eq. 6), N × N.
    pub g: DMatrix<f64>,
}

impl Network {
    /// Converts a validated grid to per unit and builds G.
    ///
    /// Lines by [`line_conductances_pu`].
    pub fn from_grid(grid: &Grid) -> Network {
        let b = grid.bases();
        let bus_ix = |id: &str| BusIx(grid.bus_index(id).expect("validated grid: bus exists"));
        let buses = grid
            .buses()
            .iter()
            .map(|bus| match bus.kind {
                BusKind::Slack { v_pu } => PuBus::Slack { v_pu },
                BusKind::P { p_mw } => PuBus::P {
                    p_pu: b.p_to_pu(p_mw),
                },
                BusKind::Droop {
                    v_set_pu,
                    p_set_mw,
                    droop_pu,
                } => PuBus::Droop {
                    v_set_pu,
                    p_set_pu: b.p_to_pu(p_set_mw),
                    k_pu: droop_pu,
                },
            })
            .collect();
        let lines = grid
            .lines()
            .iter()
            .map(|l| {
                let (g_series_pu, g_shunt_pu) = line_conductances_pu(l, &b);
                PuLine {
                    from: bus_ix(&l.from),
                    to: bus_ix(&l.to),
                    g_series_pu,
                    g_shunt_pu,
                    circuits: l.circuits,
                }
            })
            .collect();
        let pfcs = grid
            .pfcs()
            .iter()
            .map(|p| {
                let control = match (p.mode, &p.control) {
                    (PfcMode::Blocked, _) => PuPfcControl::Blocked,
                    (PfcMode::Fixed, _) => PuPfcControl::Fixed { n_h: p.n_h },
                    (PfcMode::Power { p_target_mw }, Some(c)) => PuPfcControl::Power {
                        line: LineIx(grid.line_index(&c.line).expect("validated grid: line exists")),
                        at: bus_ix(&c.at),
                        target_pu: b.p_to_pu(p_target_mw),
                        n_h_initial: p.n_h,
                    },
                    (PfcMode::Power { .. }, None) => unreachable!("validated grid: power mode has a line"),
                };
                PuPfc {
                    input: bus_ix(&p.input),
                    output: bus_ix(&p.output),
                    control,
                    n_h_max: p.n_h_max,
                }
            })
            .collect();
        let mut net = Network {
            bases: b,
            buses,
            lines,
            pfcs,
            g: DMatrix::zeros(0, 0),
        };
        net.g = conductance_matrix(net.buses.len(), &net.lines);
        net
    }

    /// Number of buses N.
    pub fn n_bus(&self) -> usize {
        self.buses.len()
    }
}

/// A line's series conductance (all circuits) and total shunt conductance, per unit:
/// `r = conductors · r_ohm / circuits / Z_base` (or the line's `r_pu` as given), `g = 1/r`,
/// `g_sh = g_us_per_km · 1e-6 · length_km · circuits / conductors · Z_base`.
pub fn line_conductances_pu(l: &Line, b: &Bases) -> (f64, f64) {
    let r_pu = match l.resistance {
        Resistance::PerUnit { r_pu } => r_pu,
        Resistance::Ohm { r_ohm } => b.loop_r_pu(r_ohm, l.circuits),
        Resistance::PerKm { r_ohm_per_km } => {
            b.loop_r_pu(r_ohm_per_km * l.length_km.unwrap_or(0.0), l.circuits)
        }
    };
    let g_siemens = l.g_us_per_km * 1e-6 * l.length_km.unwrap_or(0.0);
    (1.0 / r_pu, b.shunt_g_pu(g_siemens, l.circuits))
}

/// Builds the conductance matrix of eq. 6:
///
/// ```text
/// G_ii = Σ_j (g_ij + g_si)     (driving-point conductance, with the shunt halves at bus i)
/// G_ij = −g_ij                 (transfer conductance, i ≠ j)
/// ```
///
/// so that `I = G · V` (eq. 5). Parallel lines between the same buses add up.
pub fn conductance_matrix(n_bus: usize, lines: &[PuLine]) -> DMatrix<f64> {
    let mut g = DMatrix::zeros(n_bus, n_bus);
    for l in lines {
        let (f, t) = (l.from.0, l.to.0);
        let half = 0.5 * l.g_shunt_pu;
        g[(f, f)] += l.g_series_pu + half;
        g[(t, t)] += l.g_series_pu + half;
        g[(f, t)] -= l.g_series_pu;
        g[(t, f)] -= l.g_series_pu;
    }
    g
}
