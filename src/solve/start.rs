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
    // Per island: the first slack's voltage, or the sum and count of droop set-points.
    let mut slack: Vec<Option<f64>> = vec![None; n];
    let mut droop = vec![(0.0, 0usize); n];
    // Per island, for the deadband start: Σ P_sched at V_set, Σ deadband, Σ 1/k, droops with a band.
    let mut sched = vec![0.0; n];
    let mut band = vec![(0.0, 0.0, 0usize); n];
    for (b, bus) in net.buses.iter().enumerate() {
        let r = islands.find(b);
        match *bus {
            // A bus out of service is a slack at 0 pu on its own: not a set-point.
            PuBus::Slack { v_pu } if v_pu > 0.0 => {
                slack[r].get_or_insert(v_pu);
            }
            PuBus::Slack { .. } => {}
            PuBus::P { p_pu } => sched[r] += p_pu,
            PuBus::Droop {
                v_set_pu,
                p_set_pu,
                k_pu,
                deadband_pu,
            } => {
                droop[r].0 += v_set_pu;
                droop[r].1 += 1;
                sched[r] += p_set_pu;
                if deadband_pu > 0.0 {
                    band[r].0 += deadband_pu;
                    band[r].1 += 1.0 / k_pu;
                    band[r].2 += 1;
                }
            }
        }
    }
    layout
        .groups
        .iter()
        .map(|g| {
            let r = islands.find(g.root.0);
            let (sum, count) = droop[r];
            match (slack[r], count) {
                (Some(v), _) => v,
                (None, 0) => 1.0,
                (None, c) if band[r].2 == c => {
                    // Every reference has a deadband: start on the droops' active side.
                    let (v_set, db) = (sum / c as f64, band[r].0 / c as f64);
                    let k_eff = 1.0 / band[r].1;
                    let shift = (k_eff * sched[r].abs()).max(1e-3);
                    let v = if sched[r] <= 0.0 {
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
