//! The documented start: every group root at the voltage set-point of its island (lines and
//! converters together) — its slack's `v_pu`, or else the mean `v_set_pu` of its droop buses, or
//! 1 pu — and every ratio at its initial value.
//!
//! An island whose only voltage references are droop buses with a deadband starts outside the
//! bands, on the side the island's balance asks for: inside every band each droop injects its
//! fixed `P_set`, so no equation sets the voltage level there and the first Jacobian is singular.
//! The start is the droop law's own estimate, `V = edge ∓ k_eff · |Σ P_sched|` (edge: the mean band
//! edge on that side; `k_eff`: the droops in parallel), below the bands for a net load (losses
//! count as load) and above them for a net surplus.

use crate::equations::Layout;
use crate::graph::UnionFind;
use crate::network::{Network, PuBus, Tying};

/// The start voltage of each group root of `layout`.
pub(crate) fn start_voltages(net: &Network, layout: &Layout) -> Vec<f64> {
    let n = net.n_bus();
    let mut islands = UnionFind::new(n);
    for l in net.lines.iter().filter(|l| l.g_series_pu > 0.0) {
        islands.union(l.from.0, l.to.0);
    }
    for (_, i, o, tying) in net.converters() {
        if tying != Tying::Out {
            islands.union(i.0, o.0);
        }
    }
    // Per island, numbered in order of its first bus (most grids have one): the first slack's
    // voltage, the sum and count of droop set-points and, for the deadband start, Σ P_sched at
    // V_set, Σ deadband, Σ 1/k and the droops with a band.
    // `n`: not numbered yet (a fill that is not a byte pattern, unlike `usize::MAX`'s memset).
    let mut number = vec![n; n];
    let mut per_island: Vec<Island> = Vec::new();
    for (b, bus) in net.buses.iter().enumerate() {
        let r = islands.find(b);
        if number[r] == n {
            number[r] = per_island.len();
            per_island.push(Island::default());
        }
        let island = &mut per_island[number[r]];
        match *bus {
            // A bus out of service is a slack at 0 pu on its own: not a set-point.
            PuBus::Slack { v_pu } if v_pu > 0.0 => {
                island.slack.get_or_insert(v_pu);
            }
            PuBus::Slack { .. } => {}
            PuBus::P { p_pu } => island.sched += p_pu,
            PuBus::Droop {
                v_set_pu,
                p_set_pu,
                k_pu,
                deadband_pu,
            } => {
                island.droop.0 += v_set_pu;
                island.droop.1 += 1;
                island.sched += p_set_pu;
                if deadband_pu > 0.0 {
                    island.band.0 += deadband_pu;
                    island.band.1 += 1.0 / k_pu;
                    island.band.2 += 1;
                }
            }
        }
    }
    layout
        .groups
        .iter()
        .map(|g| {
            let island = &per_island[number[islands.find(g.root.0)]];
            let (sum, count) = island.droop;
            let (sched, band) = (island.sched, island.band);
            match (island.slack, count) {
                (Some(v), _) => v,
                (None, 0) => 1.0,
                (None, c) if band.2 == c => {
                    // Every reference has a deadband: start on the droops' active side.
                    let (v_set, db) = (sum / c as f64, band.0 / c as f64);
                    let k_eff = 1.0 / band.1;
                    let shift = (k_eff * sched.abs()).max(1e-3);
                    let v = if sched <= 0.0 {
                        v_set - db - shift
                    } else {
                        v_set + db + shift
                    };
                    v.clamp(0.5, 2.0)
                }
                (None, c) => sum / c as f64,
            }
        })
        .collect()
}

/// What the start of one island adds up.
#[derive(Debug, Clone, Copy, Default)]
struct Island {
    /// The first slack's voltage.
    slack: Option<f64>,
    /// Σ v_set and the number of droop buses.
    droop: (f64, usize),
    /// Σ P_sched at V_set.
    sched: f64,
    /// Σ deadband, Σ 1/k and the number of droops with a band.
    band: (f64, f64, usize),
}
