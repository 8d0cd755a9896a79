//! The per-unit network: matrix indices, per-unit parameters and the conductance matrix
//! (eqs. 5–6), stored sparse. This is the one place where engineering units become per unit.
//!
//! Element ids do not appear here; [`BusIx`], [`LineIx`] and [`PfcIx`] are positions in the
//! [`Grid`]'s vectors, kept as distinct types so that a line index cannot be used as a bus index.

use std::ops::Index;

use nalgebra::DMatrix;

use crate::model::{BusKind, DcdcMode, Grid, Line, PfcMode, Resistance};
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
    /// `P = P_set − (V − V_ref) / k`, `V_ref` = `V` within the deadband around `V_set`, else
    /// the nearer band edge.
    Droop {
        /// V_set, pu.
        v_set_pu: f64,
        /// P_set, pu.
        p_set_pu: f64,
        /// k, pu/pu.
        k_pu: f64,
        /// Deadband half-width, pu.
        deadband_pu: f64,
    },
}

impl PuBus {
    /// A bus type and its set-points in per unit (powers on `bases`).
    pub fn from_kind(kind: &BusKind, bases: &Bases) -> PuBus {
        match *kind {
            BusKind::Slack { v_pu } => PuBus::Slack { v_pu },
            BusKind::P { p_mw } => PuBus::P {
                p_pu: bases.p_to_pu(p_mw),
            },
            BusKind::Droop {
                v_set_pu,
                p_set_mw,
                droop_pu,
                deadband_pu,
            } => PuBus::Droop {
                v_set_pu,
                p_set_pu: bases.p_to_pu(p_set_mw),
                k_pu: droop_pu,
                deadband_pu,
            },
        }
    }

    /// The scheduled injection at voltage `v` (slack: not defined, returns 0), and its derivative.
    pub fn scheduled(&self, v: f64) -> (f64, f64) {
        match *self {
            PuBus::Slack { .. } => (0.0, 0.0),
            PuBus::P { p_pu } => (p_pu, 0.0),
            PuBus::Droop {
                v_set_pu,
                p_set_pu,
                k_pu,
                deadband_pu,
            } => {
                // Deviation beyond the band: V − (V_set + db) above it, V − (V_set − db) below.
                // Without a band this is the plain law, slope −1/k everywhere (also at V = V_set).
                let dev = v - v_set_pu;
                if deadband_pu == 0.0 {
                    (p_set_pu - dev / k_pu, -1.0 / k_pu)
                } else if dev > deadband_pu {
                    (p_set_pu - (dev - deadband_pu) / k_pu, -1.0 / k_pu)
                } else if dev < -deadband_pu {
                    (p_set_pu - (dev + deadband_pu) / k_pu, -1.0 / k_pu)
                } else {
                    (p_set_pu, 0.0)
                }
            }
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
    /// `n_H` is an unknown; the series current of `line` (all circuits) flowing into bus `at`,
    /// `(V_o − V_at)·g`, must equal `target_pu` (pu of the line's current base).
    Current {
        /// Controlled line.
        line: LineIx,
        /// Measuring end.
        at: BusIx,
        /// Target current, pu, all circuits.
        target_pu: f64,
        /// Initial guess for `n_H`.
        n_h_initial: f64,
    },
    /// `n` is an unknown; the power through the device, input → output, must equal `target_pu`
    /// (a DC/DC converter in power mode).
    Throughput {
        /// Target, pu.
        target_pu: f64,
        /// Initial guess for `n` (`1 + n` is the per-unit ratio).
        n_h_initial: f64,
    },
    /// Out of service (or at a bus out of service): the two buses are not tied.
    Out,
}

/// A two-port converter in per unit — a PFC, or a DC/DC converter after the PFCs — with
/// `V_output = (1 + n) · V_input` (pu on each bus's own base) and lossless. For a DC/DC converter,
/// `1 + n = ratio · V_base,in / V_base,out`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PuPfc {
    /// Shunt terminal (PFC) or input (DC/DC).
    pub input: BusIx,
    /// Series terminal (PFC) or output (DC/DC).
    pub output: BusIx,
    /// Mode.
    pub control: PuPfcControl,
    /// Largest `n` reachable.
    pub n_h_max: f64,
    /// Smallest `n` reachable.
    pub n_h_min: f64,
}

/// The per-unit network and its conductance matrix.
///
/// Build it with [`Network::from_grid`]. The fields are public for inspection and numerical
/// experiments; a network changed by hand must keep every index in range and `g` consistent with
/// `lines` (rebuild it with [`conductance_matrix`]), or the solver may index out of bounds.
#[derive(Debug, Clone, PartialEq)]
pub struct Network {
    /// Bases used for the conversion.
    pub bases: Bases,
    /// Buses, by [`BusIx`].
    pub buses: Vec<PuBus>,
    /// Lines, by [`LineIx`].
    pub lines: Vec<PuLine>,
    /// PFCs, by [`PfcIx`], then the DC/DC converters (from index [`Network::n_pfc`]).
    pub pfcs: Vec<PuPfc>,
    /// Conductance matrix G (eq. 6), N × N, sparse.
    pub g: Conductance,
    /// Number of PFCs at the start of `pfcs`.
    pub n_pfc: usize,
    /// Each bus's voltage base, kV.
    pub v_base_kv: Vec<f64>,
}

impl Network {
    /// Converts a validated grid to per unit and builds G.
    ///
    /// Lines by [`line_conductances_pu`].
    pub fn from_grid(grid: &Grid) -> Network {
        let b = grid.bases();
        let bus_ix = |id: &str| BusIx(grid.bus_index(id).expect("validated grid: bus exists"));
        let v_base_kv: Vec<f64> = (0..grid.buses().len()).map(|k| grid.bus_base_kv(k)).collect();
        let buses = grid
            .buses()
            .iter()
            .map(|bus| {
                if bus.in_service {
                    PuBus::from_kind(&bus.kind, &b)
                } else {
                    // A bus out of service sits at a fixed 0 pu with nothing connected.
                    PuBus::Slack { v_pu: 0.0 }
                }
            })
            .collect();
        let lines: Vec<PuLine> = grid
            .lines()
            .iter()
            .map(|l| {
                let from = bus_ix(&l.from);
                let (g_series_pu, g_shunt_pu) = if grid.line_active(l) {
                    line_conductances_pu(l, &grid.bus_bases(from.0))
                } else {
                    (0.0, 0.0)
                };
                PuLine {
                    from,
                    to: bus_ix(&l.to),
                    g_series_pu,
                    g_shunt_pu,
                    circuits: l.circuits,
                }
            })
            .collect();
        let mut pfcs: Vec<PuPfc> = grid
            .pfcs()
            .iter()
            .map(|p| {
                let control = match (p.mode, &p.control) {
                    _ if !grid.pfc_active(p) => PuPfcControl::Out,
                    (PfcMode::Blocked, _) => PuPfcControl::Blocked,
                    (PfcMode::Fixed, _) => PuPfcControl::Fixed { n_h: p.n_h },
                    (PfcMode::Power { p_target_mw }, Some(c)) => PuPfcControl::Power {
                        line: LineIx(grid.line_index(&c.line).expect("validated grid: line exists")),
                        at: bus_ix(&c.at),
                        target_pu: b.p_to_pu(p_target_mw),
                        n_h_initial: p.n_h,
                    },
                    (PfcMode::Current { i_target_ka }, Some(c)) => {
                        let line = grid.line_index(&c.line).expect("validated grid: line exists");
                        let l = &grid.lines()[line];
                        // Per circuit in kA → all circuits in pu of the line's own current base.
                        let i_base_ka = b.power_mw / v_base_kv[bus_ix(&l.from).0];
                        PuPfcControl::Current {
                            line: LineIx(line),
                            at: bus_ix(&c.at),
                            target_pu: i_target_ka * f64::from(l.circuits) / i_base_ka,
                            n_h_initial: p.n_h,
                        }
                    }
                    (_, None) => unreachable!("validated grid: power and current modes have a line"),
                };
                PuPfc {
                    input: bus_ix(&p.input),
                    output: bus_ix(&p.output),
                    control,
                    n_h_max: p.n_h_max,
                    n_h_min: p.n_h_min.unwrap_or(-p.n_h_max),
                }
            })
            .collect();
        let n_pfc = pfcs.len();
        for d in grid.dcdcs() {
            let (input, output) = (bus_ix(&d.input), bus_ix(&d.output));
            // 1 + n = ratio · V_base,in / V_base,out.
            let k = v_base_kv[input.0] / v_base_kv[output.0];
            let control = match d.mode {
                _ if !grid.dcdc_active(d) => PuPfcControl::Out,
                DcdcMode::Fixed => PuPfcControl::Fixed {
                    n_h: d.ratio * k - 1.0,
                },
                DcdcMode::Power { p_mw } => PuPfcControl::Throughput {
                    target_pu: b.p_to_pu(p_mw),
                    n_h_initial: d.ratio * k - 1.0,
                },
            };
            pfcs.push(PuPfc {
                input,
                output,
                control,
                n_h_max: d.ratio_max.map_or(f64::INFINITY, |r| r * k - 1.0),
                n_h_min: d.ratio_min.map_or(-1.0, |r| r * k - 1.0),
            });
        }
        let g = conductance_matrix(grid.buses().len(), &lines);
        Network {
            bases: b,
            buses,
            lines,
            pfcs,
            g,
            n_pfc,
            v_base_kv,
        }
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

/// The conductance matrix G of eq. 6 in compressed sparse row form, both triangles stored, with a
/// diagonal entry in every row (zero for a bus without lines):
///
/// ```text
/// G_ii = Σ_j (g_ij + g_si)     (driving-point conductance, with the shunt halves at bus i)
/// G_ij = −g_ij                 (transfer conductance, i ≠ j; parallel lines add up)
/// ```
///
/// so that `I = G · V` (eq. 5). Storage is O(N + lines). Beside the entries it keeps the shunt
/// conductance at each bus, `g_s,i = Σ_j G_ij`, as summed from the line shunts, so that the
/// current can be evaluated in branch form (see [`Conductance::current_into`]).
#[derive(Debug, Clone, PartialEq)]
pub struct Conductance {
    row_ptr: Vec<usize>,
    col: Vec<usize>,
    val: Vec<f64>,
    diag: Vec<usize>,
    shunt: Vec<f64>,
}

impl Conductance {
    /// Order N.
    pub fn n(&self) -> usize {
        self.diag.len()
    }

    /// Stored entries (diagonal included).
    pub fn nnz(&self) -> usize {
        self.val.len()
    }

    /// Row `i`: its column indices (ascending) and values.
    pub fn row(&self, i: usize) -> (&[usize], &[f64]) {
        let r = self.row_ptr[i]..self.row_ptr[i + 1];
        (&self.col[r.clone()], &self.val[r])
    }

    /// Position of the diagonal entry of row `i` in the value array of [`Self::row`]'s storage.
    pub fn diag_position(&self, i: usize) -> usize {
        self.diag[i] - self.row_ptr[i]
    }

    /// The shunt conductance at bus `i`, `Σ_j G_ij` (pu).
    pub fn shunt(&self, i: usize) -> f64 {
        self.shunt[i]
    }

    /// `I_i = Σ_j G_ij V_j` in branch form, `Σ_{j≠i} g_ij (V_i − V_j) + g_s,i V_i`, for every bus.
    ///
    /// The two forms are equal in exact arithmetic; the branch form does not cancel
    /// `G_ii V_i` against `Σ G_ij V_j`, so that a line of tiny resistance (huge `g`) carries its
    /// current to the precision the voltage difference allows. Also returns, per bus,
    /// `Σ_{j≠i} g_ij (|V_i| + |V_j|)`, the size of the terms, for the round-off floor.
    pub fn current_into(&self, v: &[f64], current: &mut [f64], scale: &mut [f64]) {
        for i in 0..self.n() {
            let (cols, vals) = self.row(i);
            let vi = v[i];
            let (mut acc, mut size) = (self.shunt[i] * vi, 0.0);
            for (&j, &gij) in cols.iter().zip(vals) {
                if j != i {
                    acc -= gij * (vi - v[j]);
                    size -= gij * (vi.abs() + v[j].abs());
                }
            }
            current[i] = acc;
            scale[i] = size;
        }
    }

    /// The dense matrix (for tests and inspection; O(N²) memory).
    pub fn to_dense(&self) -> DMatrix<f64> {
        let n = self.n();
        let mut d = DMatrix::zeros(n, n);
        for i in 0..n {
            let (cols, vals) = self.row(i);
            for (&j, &x) in cols.iter().zip(vals) {
                d[(i, j)] = x;
            }
        }
        d
    }
}

impl Index<(usize, usize)> for Conductance {
    type Output = f64;

    /// `G[(i, j)]`, zero where no line joins `i` and `j` (binary search in row `i`).
    fn index(&self, (i, j): (usize, usize)) -> &f64 {
        let (cols, vals) = self.row(i);
        match cols.binary_search(&j) {
            Ok(k) => &vals[k],
            Err(_) => &0.0,
        }
    }
}

/// Builds the conductance matrix of eq. 6 from the line list in O(N + lines · log degree); see
/// [`Conductance`]. Line ends must be below `n_bus`.
pub fn conductance_matrix(n_bus: usize, lines: &[PuLine]) -> Conductance {
    // Count the entries of each row: the diagonal plus one per line end.
    let mut count = vec![1usize; n_bus];
    for l in lines {
        count[l.from.0] += 1;
        count[l.to.0] += 1;
    }
    let mut row_ptr = Vec::with_capacity(n_bus + 1);
    row_ptr.push(0);
    for c in &count {
        row_ptr.push(row_ptr.last().copied().unwrap_or(0) + c);
    }
    let total = row_ptr[n_bus];
    let mut entries: Vec<(usize, f64)> = vec![(0, 0.0); total];
    let mut fill: Vec<usize> = row_ptr[..n_bus].to_vec();
    let mut shunt = vec![0.0; n_bus];
    for (i, slot) in fill.iter_mut().enumerate() {
        entries[*slot] = (i, 0.0);
        *slot += 1;
    }
    for l in lines {
        let (f, t) = (l.from.0, l.to.0);
        let half = 0.5 * l.g_shunt_pu;
        entries[row_ptr[f]].1 += l.g_series_pu + half;
        entries[row_ptr[t]].1 += l.g_series_pu + half;
        shunt[f] += half;
        shunt[t] += half;
        entries[fill[f]] = (t, -l.g_series_pu);
        fill[f] += 1;
        entries[fill[t]] = (f, -l.g_series_pu);
        fill[t] += 1;
    }
    // Sort each row by column and merge parallel lines.
    let mut col = Vec::with_capacity(total);
    let mut val = Vec::with_capacity(total);
    let mut diag = Vec::with_capacity(n_bus);
    let mut new_ptr = Vec::with_capacity(n_bus + 1);
    new_ptr.push(0);
    for i in 0..n_bus {
        let row = &mut entries[row_ptr[i]..row_ptr[i + 1]];
        row.sort_unstable_by_key(|e| e.0);
        for &(j, x) in row.iter() {
            if col.len() > *new_ptr.last().unwrap_or(&0) && col.last() == Some(&j) {
                if let Some(last) = val.last_mut() {
                    *last += x;
                }
            } else {
                if j == i {
                    diag.push(col.len());
                }
                col.push(j);
                val.push(x);
            }
        }
        new_ptr.push(col.len());
    }
    Conductance {
        row_ptr: new_ptr,
        col,
        val,
        diag,
        shunt,
    }
}
