//! Realistic generated grids: meshed DC overlay grids of any size, laid out like real ones.
//!
//! Buses are random points in a square whose side grows with `√n` (one bus per 150 km × 150 km
//! on average). Each bus is tied to its two or three nearest geographic neighbours, found with a
//! uniform bucket grid, shortest lines first and leaving out any line that would cross a shorter
//! one, so the graph is sparse (mean degree ≈ 3.2) and planar but for the rare lines that then
//! join its components by their nearest pairs. Line lengths are the distances times a route
//! factor of 1.1 (at least 10 km; about 125 km on average). Lines are ±400 kV overhead lines or, in an offshore strip along the east
//! side of the plane and for a few others, cables, with CIGRE B4 DCS3's per-km resistances and
//! ratings (overhead 0.0114 Ω/km, 3.5 kA; cable 0.0095 Ω/km, 2.265 kA); some have two circuits.
//!
//! Powers are local and balanced: each line is given a random "intended" flow of up to a fifth of
//! its capacity, and each bus injects what its lines would carry away. The linearized DC flow
//! (solved by conjugate gradients, O(nnz · iterations)) is then checked, and all powers scaled
//! down if a line would be loaded above 60 % or a voltage would deviate by more than 3 %. One bus
//! near the centre is the slack, about 1 % are droop buses (at least one from 50 buses on), the
//! rest P buses.
//!
//! Optional PFCs in power mode go on lines outside a random spanning tree that share no bus with
//! each other, so that no such line is a bridge and even all of them together do not cut off a
//! part of the grid (which would leave its voltage level undetermined). For a line ending at bus
//! `X`, a junction `X-s{k}` is added, the line's end is moved there, and PFC `PFC{k}` ties `X` (input) to `X-s{k}` (output), holding the power received at
//! `X-s{k}` at its linearized base flow × (1 ± 5 %), reachable with a small `n_H`.
//!
//! Generation is O(n log n) in time (the sorts of the line list) and linear in memory; 100 000
//! buses take under a second in release. [`Grid::new`]'s validation is the part that is not
//! linear: it costs O(n) per power-mode PFC (some 40 ms each at 100 000 buses). Everything is
//! deterministic for a seed.

use crate::error::ValidationError;
use crate::generate::rng::SplitMix64;
use crate::graph::{Adjacency, UnionFind};
use crate::model::{Bus, BusKind, ControlledLine, Grid, Line, LineKind, Pfc, PfcMode, Resistance};
use crate::units::{Bases, Configuration};

/// Largest grid [`generate`] builds, to keep an absurd request from exhausting memory.
pub const MAX_GENERATED_BUSES: usize = 1_000_000;

/// Side of the square area per bus, km: the whole square's side is `√n` times this.
const SPACING_KM: f64 = 150.0;
/// Share of buses tied to their 3 nearest neighbours (the others to 2), before crossing lines are
/// left out.
const K3_SHARE: f64 = 0.6;
/// Line length over straight-line distance.
const ROUTE_FACTOR: f64 = 1.1;
/// Shortest line, km.
const MIN_LENGTH_KM: f64 = 10.0;
/// CIGRE B4 DCS3, ±400 kV overhead line: Ω/km per conductor, kA per circuit.
const OHL_R_OHM_PER_KM: f64 = 0.0114;
const OHL_RATED_KA: f64 = 3.5;
/// CIGRE B4 DCS3, ±400 kV cable.
const CABLE_R_OHM_PER_KM: f64 = 0.0095;
const CABLE_RATED_KA: f64 = 2.265;
/// Intended flow of a line: up to this fraction of its capacity.
const FLOW_FRACTION: f64 = 0.2;
/// Largest linearized loading and voltage deviation accepted before the powers are scaled down.
const MAX_LOADING: f64 = 0.6;
const MAX_DV_PU: f64 = 0.03;
/// Work budget of the linearized flow's conjugate gradients, in matrix entries × iterations: enough
/// to converge on grids of a few thousand buses, and at least [`CG_MIN_ITERATIONS`] beyond, so that
/// the time stays linear in the size of the grid.
const CG_WORK: usize = 20_000_000;
const CG_MIN_ITERATIONS: usize = 150;

/// What to generate. `GenerateOptions::new(n, seed)` gives `n` buses and no PFCs.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct GenerateOptions {
    /// Number of buses before the PFC junctions are added (at least 2).
    pub buses: usize,
    /// Seed of the random generator: the same options give the same grid.
    pub seed: u64,
    /// Number of power-mode PFCs; each adds one junction bus.
    pub pfcs: usize,
}

impl GenerateOptions {
    /// `buses` buses, no PFCs.
    pub fn new(buses: usize, seed: u64) -> Self {
        GenerateOptions { buses, seed, pfcs: 0 }
    }

    /// The same options with `pfcs` PFCs.
    pub fn with_pfcs(self, pfcs: usize) -> Self {
        GenerateOptions { pfcs, ..self }
    }
}

impl Default for GenerateOptions {
    /// 100 buses, seed 0, no PFCs.
    fn default() -> Self {
        GenerateOptions::new(100, 0)
    }
}

/// Why [`generate`] could not build the grid.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum GenerateError {
    /// Fewer than two buses, or more than [`MAX_GENERATED_BUSES`].
    #[error("cannot generate a grid of {buses} buses: between 2 and {max} are supported")]
    BusCount {
        /// The requested number.
        buses: usize,
        /// [`MAX_GENERATED_BUSES`].
        max: usize,
    },
    /// Not enough lines outside a spanning tree that share no bus with each other for the PFCs.
    #[error(
        "cannot place {requested} PFCs: the generated {buses}-bus grid has only {available} suitable lines \
         (outside a spanning tree, no shared bus)"
    )]
    TooManyPfcs {
        /// PFCs requested.
        requested: usize,
        /// Suitable lines found.
        available: usize,
        /// Buses of the grid.
        buses: usize,
    },
    /// The generated grid failed validation (a bug in the generator).
    #[error("generated grid is invalid: {0}")]
    Invalid(#[from] ValidationError),
}

/// Generates a realistic meshed HVDC overlay grid (see the [module documentation](self)).
///
/// ±400 kV bipolar on 500 MW / 800 kV bases. Bus ids are `B1`..`Bn` (then `B{x}-s{k}` for the PFC
/// junctions), line ids `L1`.., PFC ids `PFC1`...
///
/// ```
/// use hvdcflow::generate::{generate, GenerateOptions};
/// use hvdcflow::SolveOptions;
///
/// let grid = generate(&GenerateOptions::new(40, 7).with_pfcs(2))?;
/// assert_eq!(grid.buses().len(), 42);
/// assert_eq!(grid.pfcs().len(), 2);
/// let pf = grid.solve(&SolveOptions::default())?;
/// assert!(pf.lines.iter().all(|l| l.loading_percent.unwrap() < 100.0));
/// assert!(generate(&GenerateOptions::new(1, 7)).is_err());
/// # Ok::<(), Box<dyn std::error::Error>>(())
/// ```
pub fn generate(opts: &GenerateOptions) -> Result<Grid, GenerateError> {
    let n = opts.buses;
    if !(2..=MAX_GENERATED_BUSES).contains(&n) {
        return Err(GenerateError::BusCount {
            buses: n,
            max: MAX_GENERATED_BUSES,
        });
    }
    let mut rng = SplitMix64::new(opts.seed ^ 0x6A09_E667_F3BC_C908);
    let Layout { pts, side, edges } = layout(n, &mut rng);

    let bases = Bases {
        power_mw: 500.0,
        voltage_kv: 800.0,
        configuration: Configuration::Bipolar,
    };
    let ids: Vec<String> = (0..n).map(bus_id).collect();
    let offshore_x = 0.8 * side;
    let mut lines: Vec<Line> = Vec::with_capacity(edges.len());
    let mut cap_pu = Vec::with_capacity(edges.len());
    let mut g_pu = Vec::with_capacity(edges.len());
    for (e, &(a, b)) in edges.iter().enumerate() {
        let (pa, pb) = (pts[a], pts[b]);
        let d = ((pa.0 - pb.0).powi(2) + (pa.1 - pb.1).powi(2)).sqrt();
        let length = ((d * ROUTE_FACTOR * 10.0).round() / 10.0).max(MIN_LENGTH_KM);
        let cable = 0.5 * (pa.0 + pb.0) > offshore_x || rng.uniform(0.0, 1.0) < 0.05;
        let circuits = if rng.uniform(0.0, 1.0) < 0.15 { 2 } else { 1 };
        let (r, rated, kind) = if cable {
            (CABLE_R_OHM_PER_KM, CABLE_RATED_KA, LineKind::Cable)
        } else {
            (OHL_R_OHM_PER_KM, OHL_RATED_KA, LineKind::Overhead)
        };
        cap_pu.push(f64::from(circuits) * rated / bases.current_ka());
        g_pu.push(1.0 / bases.loop_r_pu(r * length, circuits));
        lines.push(Line {
            rating_mw: None,
            in_service: true,
            id: format!("L{}", e + 1),
            from: ids[a].clone(),
            to: ids[b].clone(),
            kind: Some(kind),
            resistance: Resistance::PerKm { r_ohm_per_km: r },
            length_km: Some(length),
            circuits,
            rated_current_ka: Some(rated),
            g_us_per_km: 0.0,
        });
    }

    // Local, balanced powers (pu): each bus sends out what its lines' intended flows carry away.
    let mut p = vec![0.0; n];
    for (e, &(a, b)) in edges.iter().enumerate() {
        let f = FLOW_FRACTION * cap_pu[e] * rng.uniform(-1.0, 1.0);
        p[a] += f;
        p[b] -= f;
    }
    // The slack nearest the centre; droop buses at random among the others.
    let c = side / 2.0;
    let dist_c = |i: usize| (pts[i].0 - c).powi(2) + (pts[i].1 - c).powi(2);
    let slack = (0..n)
        .min_by(|&i, &j| dist_c(i).total_cmp(&dist_c(j)))
        .unwrap_or(0);
    let n_droop = if n >= 50 { (n / 100).max(1) } else { 0 };
    let mut droop_k = vec![0.0; n]; // 0: not a droop bus
    let mut placed = 0;
    while placed < n_droop {
        let i = rng.below(n);
        if i != slack && droop_k[i] == 0.0 {
            droop_k[i] = (rng.uniform(0.05, 0.1) * 1000.0).round() / 1000.0;
            placed += 1;
        }
    }

    // Linearized flow: check loading and voltages, scale the powers down if needed.
    let ends: Vec<Option<(usize, usize)>> = edges.iter().map(|&e| Some(e)).collect();
    let adj = Adjacency::new(n, &ends);
    let mut dv = linear_deviations(&adj, &g_pu, &droop_k, slack, &p);
    let flow = |dv: &[f64], e: usize| g_pu[e] * (dv[edges[e].0] - dv[edges[e].1]);
    let max_loading = (0..edges.len())
        .map(|e| flow(&dv, e).abs() / cap_pu[e])
        .fold(0.0, f64::max);
    let max_dv = dv.iter().fold(0.0_f64, |m, x| m.max(x.abs()));
    let scale = (MAX_LOADING / max_loading).min(MAX_DV_PU / max_dv).min(1.0);
    if scale.is_finite() && scale < 1.0 {
        p.iter_mut().chain(dv.iter_mut()).for_each(|x| *x *= scale);
    }
    let mw = |pu: f64| (bases.p_to_mw(pu) * 10.0).round() / 10.0;
    let mut buses: Vec<Bus> = (0..n)
        .map(|i| Bus {
            v_min_pu: None,
            v_max_pu: None,
            base_voltage_kv: None,
            in_service: true,
            id: ids[i].clone(),
            kind: if i == slack {
                BusKind::Slack { v_pu: 1.0 }
            } else if droop_k[i] > 0.0 {
                BusKind::Droop {
                    deadband_pu: 0.0,
                    v_set_pu: 1.0,
                    p_set_mw: mw(p[i]),
                    droop_pu: droop_k[i],
                }
            } else {
                BusKind::P { p_mw: mw(p[i]) }
            },
        })
        .collect();

    // PFCs on lines outside a random spanning tree, without a shared bus, in random order.
    let mut pfcs = Vec::with_capacity(opts.pfcs.min(n));
    if opts.pfcs > 0 {
        let mut order: Vec<usize> = (0..edges.len()).collect();
        for k in (1..order.len()).rev() {
            order.swap(k, rng.below(k + 1));
        }
        let mut tree = UnionFind::new(n);
        // Kept: not a tree edge.
        order.retain(|&e| !tree.union(edges[e].0, edges[e].1));
        let mut used = vec![false; n];
        let mut chosen = Vec::with_capacity(opts.pfcs.min(n));
        for e in order {
            let (a, b) = edges[e];
            if !used[a] && !used[b] {
                used[a] = true;
                used[b] = true;
                chosen.push(e);
                if chosen.len() == opts.pfcs {
                    break;
                }
            }
        }
        if chosen.len() < opts.pfcs {
            return Err(GenerateError::TooManyPfcs {
                requested: opts.pfcs,
                available: chosen.len(),
                buses: n,
            });
        }
        for (k, e) in chosen.into_iter().enumerate() {
            let (a, b) = edges[e];
            let at_to = rng.below(2) == 0;
            let (x, y) = if at_to { (b, a) } else { (a, b) };
            // Received at x from y, linearized; the target a few per cent off it.
            let received = g_pu[e] * (dv[y] - dv[x]);
            let factor = if rng.below(2) == 0 { 1.05 } else { 0.95 };
            let junction = format!("{}-s{}", bus_id(x), k + 1);
            buses.push(Bus {
                v_min_pu: None,
                v_max_pu: None,
                base_voltage_kv: None,
                in_service: true,
                id: junction.clone(),
                kind: BusKind::P { p_mw: 0.0 },
            });
            let line = &mut lines[e];
            if at_to {
                line.to = junction.clone();
            } else {
                line.from = junction.clone();
            }
            pfcs.push(Pfc {
                n_h_min: None,
                rating_mw: None,
                in_service: true,
                id: format!("PFC{}", k + 1),
                input: bus_id(x),
                output: junction.clone(),
                mode: PfcMode::Power {
                    p_target_mw: mw(received * factor),
                },
                n_h: 0.0,
                control: Some(ControlledLine {
                    line: line.id.clone(),
                    at: junction,
                }),
                n_h_max: crate::model::DEFAULT_N_H_MAX,
            });
        }
    }
    let name = format!(
        "generated {n}-bus overlay grid (seed {}, {} PFCs)",
        opts.seed, opts.pfcs
    );
    Ok(Grid::new(name, bases, buses, lines, pfcs)?)
}

/// Bus positions (km) in a square of side `side`, and the lines as sorted, distinct index pairs:
/// each bus tied to its 2 or 3 nearest neighbours, then the components joined.
fn layout(n: usize, rng: &mut SplitMix64) -> Layout {
    let side = SPACING_KM * (n as f64).sqrt();
    let pts: Vec<(f64, f64)> = (0..n)
        .map(|_| (rng.uniform(0.0, side), rng.uniform(0.0, side)))
        .collect();
    // Number the buses cell by cell, so that neighbours are near each other in memory too.
    let pts: Vec<(f64, f64)> = Buckets::new(&pts, side).items.iter().map(|&i| pts[i]).collect();
    let index = Buckets::new(&pts, side);

    // Each bus to its 2 or 3 nearest neighbours, shortest first, leaving out a line that would
    // cross one already drawn (a shorter one): the graph stays nearly planar, like a real grid.
    let mut candidates: Vec<(f64, usize, usize)> = Vec::with_capacity(3 * n);
    let mut near = Vec::new();
    for i in 0..n {
        let k = if rng.uniform(0.0, 1.0) < K3_SHARE { 3 } else { 2 };
        index.nearest(&pts, i, k, |_| true, &mut near);
        candidates.extend(near.iter().map(|&(d2, j)| (d2, i.min(j), i.max(j))));
    }
    candidates.sort_unstable_by(|x, y| x.0.total_cmp(&y.0).then((x.1, x.2).cmp(&(y.1, y.2))));
    candidates.dedup_by_key(|c| (c.1, c.2));
    let mut neighbours: Vec<Vec<usize>> = vec![Vec::new(); n];
    let mut edges: Vec<(usize, usize)> = Vec::with_capacity(candidates.len());
    for (d2, a, b) in candidates {
        if !index.crosses_drawn(&pts, &neighbours, a, b, d2.sqrt()) {
            neighbours[a].push(b);
            neighbours[b].push(a);
            edges.push((a, b));
        }
    }
    edges.sort_unstable();
    connect_components(&pts, &index, n, &mut edges);

    Layout { pts, side, edges }
}

/// The geometry of a generated grid: see [`layout`].
struct Layout {
    /// Bus positions, km.
    pts: Vec<(f64, f64)>,
    /// Side of the square, km.
    side: f64,
    /// Lines as (smaller, larger) bus index, sorted.
    edges: Vec<(usize, usize)>,
}

fn bus_id(i: usize) -> String {
    format!("B{}", i + 1)
}

/// A uniform grid of square cells over the plane, about one point per cell, with the points of
/// each cell stored contiguously (counting sort).
struct Buckets {
    cell: f64,
    m: usize,
    start: Vec<usize>,
    items: Vec<usize>,
}

impl Buckets {
    fn new(pts: &[(f64, f64)], side: f64) -> Self {
        let m = ((pts.len() as f64).sqrt().ceil() as usize).max(1);
        let cell = side / m as f64;
        let mut b = Buckets {
            cell,
            m,
            start: vec![0; m * m + 1],
            items: vec![0; pts.len()],
        };
        for &pt in pts {
            let c = b.cell_of(pt);
            b.start[c + 1] += 1;
        }
        for c in 0..m * m {
            b.start[c + 1] += b.start[c];
        }
        let mut fill = b.start.clone();
        for (i, &pt) in pts.iter().enumerate() {
            let c = b.cell_of(pt);
            b.items[fill[c]] = i;
            fill[c] += 1;
        }
        b
    }

    fn coord(&self, x: f64) -> usize {
        ((x / self.cell).max(0.0) as usize).min(self.m - 1)
    }

    fn cell_of(&self, (x, y): (f64, f64)) -> usize {
        self.coord(y) * self.m + self.coord(x)
    }

    /// The `k` points nearest to point `i` (other than `i`) that pass `keep`, as (squared
    /// distance, index), nearest first, into `out`. Searches rings of cells outwards and stops
    /// once no farther ring can hold a nearer point.
    fn nearest(
        &self,
        pts: &[(f64, f64)],
        i: usize,
        k: usize,
        keep: impl Fn(usize) -> bool,
        out: &mut Vec<(f64, usize)>,
    ) {
        out.clear();
        let (x, y) = pts[i];
        let (cx, cy) = (self.coord(x) as isize, self.coord(y) as isize);
        let m = self.m as isize;
        for r in 0..=m {
            for gy in (cy - r).max(0)..=(cy + r).min(m - 1) {
                // A row at the ring's top or bottom is on the ring whole; the others only at the ends.
                let (lo, hi) = ((cx - r).max(0), (cx + r).min(m - 1));
                let ends = [cx - r, cx + r];
                let whole = gy == cy - r || gy == cy + r;
                let cols = (lo..=hi).filter(|gx| whole || ends.contains(gx));
                for gx in cols {
                    let c = (gy * m + gx) as usize;
                    for &j in &self.items[self.start[c]..self.start[c + 1]] {
                        if j == i || !keep(j) {
                            continue;
                        }
                        let d = (pts[j].0 - x).powi(2) + (pts[j].1 - y).powi(2);
                        if out.len() < k || d < out[out.len() - 1].0 {
                            let pos = out.partition_point(|&(dd, jj)| (dd, jj) < (d, j));
                            out.insert(pos, (d, j));
                            out.truncate(k);
                        }
                    }
                }
            }
            let reach = r as f64 * self.cell;
            if out.len() == k && out[k - 1].0 <= reach * reach {
                break;
            }
        }
    }
}

/// Whether segments ab and cd cross at a point inside both.
fn segments_cross(a: (f64, f64), b: (f64, f64), c: (f64, f64), d: (f64, f64)) -> bool {
    let orient = |p: (f64, f64), q: (f64, f64), r: (f64, f64)| {
        ((q.0 - p.0) * (r.1 - p.1) - (q.1 - p.1) * (r.0 - p.0)).signum()
    };
    orient(a, b, c) * orient(a, b, d) < 0.0 && orient(c, d, a) * orient(c, d, b) < 0.0
}

impl Buckets {
    /// Whether a line from `a` to `b` (of length `len`) would cross a drawn line no longer than
    /// `len`. Such a line has an end within `len / 2` of the crossing point, which is on ab, so
    /// only the drawn lines at the points in ab's bounding box widened by `len / 2` are checked.
    fn crosses_drawn(&self, pts: &[(f64, f64)], drawn: &[Vec<usize>], a: usize, b: usize, len: f64) -> bool {
        let (pa, pb) = (pts[a], pts[b]);
        let len = 0.5 * len;
        let (x0, x1) = (self.coord(pa.0.min(pb.0) - len), self.coord(pa.0.max(pb.0) + len));
        let (y0, y1) = (self.coord(pa.1.min(pb.1) - len), self.coord(pa.1.max(pb.1) + len));
        for gy in y0..=y1 {
            for gx in x0..=x1 {
                let c = gy * self.m + gx;
                for &u in &self.items[self.start[c]..self.start[c + 1]] {
                    for &v in &drawn[u] {
                        if u != a && u != b && v != a && v != b && segments_cross(pa, pb, pts[u], pts[v]) {
                            return true;
                        }
                    }
                }
            }
        }
        false
    }
}

/// Joins the components of the graph, Borůvka-style: each component but the largest is tied to
/// the nearest bus outside it, until one is left. Keeps `edges` sorted and free of duplicates.
fn connect_components(pts: &[(f64, f64)], index: &Buckets, n: usize, edges: &mut Vec<(usize, usize)>) {
    let mut dsu = UnionFind::new(n);
    for &(a, b) in edges.iter() {
        dsu.union(a, b);
    }
    let mut near = Vec::new();
    loop {
        let comp: Vec<usize> = (0..n).map(|i| dsu.find(i)).collect();
        let mut size = vec![0usize; n];
        for &c in &comp {
            size[c] += 1;
        }
        let largest = (0..n)
            .max_by_key(|&c| (size[c], std::cmp::Reverse(c)))
            .unwrap_or(0);
        if size[largest] == n {
            return;
        }
        // Nearest foreign pair of each smaller component: (squared distance, i, j).
        let mut best: Vec<Option<(f64, usize, usize)>> = vec![None; n];
        for i in 0..n {
            if comp[i] == largest {
                continue;
            }
            index.nearest(pts, i, 1, |j| comp[j] != comp[i], &mut near);
            if let Some(&(d, j)) = near.first() {
                let slot = &mut best[comp[i]];
                if slot.is_none_or(|(bd, bi, bj)| (d, i, j) < (bd, bi, bj)) {
                    *slot = Some((d, i, j));
                }
            }
        }
        for (_, i, j) in best.into_iter().flatten() {
            edges.push((i.min(j), i.max(j)));
            dsu.union(i, j);
        }
        edges.sort_unstable();
        edges.dedup();
    }
}

/// Voltage deviations (pu) of the linearized DC flow: `Σ g (δ_i − δ_j) + δ_i / k_i = p_i` with the
/// slack's deviation 0 and `1/k` only at droop buses. Conjugate gradients with a Jacobi
/// preconditioner on the slack-reduced conductance matrix (symmetric positive definite), to a
/// relative residual of 1e-6 or within the work budget [`CG_WORK`]: an approximation (at 100 000
/// buses, 150 iterations leave flow errors of up to ~5 % of a line's capacity), used only to check
/// loadings against a generous margin and to set PFC targets near the base flow.
fn linear_deviations(adj: &Adjacency, g: &[f64], droop_k: &[f64], slack: usize, p: &[f64]) -> Vec<f64> {
    let n = adj.len();
    // Off-diagonal entries without the slack's row and column, in CSR form.
    let mut start = Vec::with_capacity(n + 1);
    let mut cols = Vec::with_capacity(2 * n);
    let mut vals = Vec::with_capacity(2 * n);
    let mut inv_diag = vec![0.0; n];
    start.push(0);
    for i in 0..n {
        if i != slack {
            let mut d = if droop_k[i] > 0.0 { 1.0 / droop_k[i] } else { 0.0 };
            for &(j, e) in adj.neighbours(i) {
                d += g[e];
                if j != slack {
                    cols.push(j);
                    vals.push(g[e]);
                }
            }
            inv_diag[i] = 1.0 / d;
        }
        start.push(cols.len());
    }
    let diag: Vec<f64> = inv_diag
        .iter()
        .map(|&x| if x > 0.0 { 1.0 / x } else { 0.0 })
        .collect();
    // Preconditioned CG with the dot products fused into the passes over the vectors.
    let mut x = vec![0.0; n];
    let mut r: Vec<f64> = (0..n).map(|i| if i == slack { 0.0 } else { p[i] }).collect();
    let mut d: Vec<f64> = r.iter().zip(&inv_diag).map(|(r, d)| r * d).collect();
    let mut q = vec![0.0; n];
    let mut rr: f64 = r.iter().map(|v| v * v).sum();
    let mut rz: f64 = r.iter().zip(&d).map(|(a, b)| a * b).sum();
    let norm0 = rr.sqrt();
    let max_iterations = (CG_WORK / (n + cols.len())).max(CG_MIN_ITERATIONS);
    for _ in 0..max_iterations {
        if norm0.is_nan() || norm0 <= 0.0 || rr.sqrt() <= 1e-6 * norm0 {
            break;
        }
        let mut dq = 0.0;
        for i in 0..n {
            let mut off = 0.0;
            for k in start[i]..start[i + 1] {
                off += vals[k] * d[cols[k]];
            }
            q[i] = diag[i] * d[i] - off;
            dq += d[i] * q[i];
        }
        if dq.is_nan() || dq <= 0.0 {
            break;
        }
        let alpha = rz / dq;
        let (mut rr_new, mut rz_new) = (0.0, 0.0);
        for i in 0..n {
            x[i] += alpha * d[i];
            r[i] -= alpha * q[i];
            rr_new += r[i] * r[i];
            rz_new += r[i] * (r[i] * inv_diag[i]);
        }
        let beta = rz_new / rz;
        (rr, rz) = (rr_new, rz_new);
        for i in 0..n {
            d[i] = r[i] * inv_diag[i] + beta * d[i];
        }
    }
    x
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn layout_is_connected_sparse_and_nearly_planar() {
        for seed in 0..5 {
            let n = 600;
            let Layout { pts, edges, .. } = layout(n, &mut SplitMix64::new(seed));
            let mut dsu = UnionFind::new(n);
            for &(a, b) in &edges {
                dsu.union(a, b);
            }
            let root = dsu.find(0);
            assert!((0..n).all(|i| dsu.find(i) == root));
            let mut crossings = 0;
            for (x, &(a, b)) in edges.iter().enumerate() {
                for &(c, d) in &edges[x + 1..] {
                    if a != c && a != d && b != c && b != d && segments_cross(pts[a], pts[b], pts[c], pts[d])
                    {
                        crossings += 1;
                    }
                }
            }
            let degree = 2.0 * edges.len() as f64 / n as f64;
            println!("seed {seed}: mean degree {degree:.3}, {crossings} crossings");
            assert!((2.5..4.0).contains(&degree), "seed {seed}: mean degree {degree}");
            let share = crossings as f64 / edges.len() as f64;
            assert!(
                share < 0.01,
                "seed {seed}: {crossings} crossings among {} lines",
                edges.len()
            );
        }
    }

    #[test]
    fn nearest_matches_brute_force() {
        let n = 300;
        let mut rng = SplitMix64::new(5);
        let side = SPACING_KM * (n as f64).sqrt();
        let pts: Vec<(f64, f64)> = (0..n)
            .map(|_| (rng.uniform(0.0, side), rng.uniform(0.0, side)))
            .collect();
        let index = Buckets::new(&pts, side);
        let mut near = Vec::new();
        for i in 0..n {
            index.nearest(&pts, i, 3, |j| j % 7 != 0, &mut near);
            let mut all: Vec<(f64, usize)> = (0..n)
                .filter(|&j| j != i && j % 7 != 0)
                .map(|j| ((pts[j].0 - pts[i].0).powi(2) + (pts[j].1 - pts[i].1).powi(2), j))
                .collect();
            all.sort_by(|x, y| x.partial_cmp(y).unwrap());
            assert_eq!(near, all[..3].to_vec(), "point {i}");
        }
    }
}
