//! The documented start: every group root at the voltage set-point of its island (lines and
//! converters together) — its slack's `v_pu`, or else the mean `v_set_pu` of its droop buses, or
//! 1 pu — and every ratio at its initial value.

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
    for (b, bus) in net.buses.iter().enumerate() {
        let r = islands.find(b);
        match *bus {
            // A bus out of service is a slack at 0 pu on its own: not a set-point.
            PuBus::Slack { v_pu } if v_pu > 0.0 => {
                slack[r].get_or_insert(v_pu);
            }
            PuBus::Slack { .. } | PuBus::P { .. } => {}
            PuBus::Droop { v_set_pu, .. } => {
                droop[r].0 += v_set_pu;
                droop[r].1 += 1;
            }
        }
    }
    layout
        .groups
        .iter()
        .map(|g| {
            let r = islands.find(g.root.0);
            let (sum, count) = droop[r];
            slack[r].unwrap_or(if count > 0 { sum / count as f64 } else { 1.0 })
        })
        .collect()
}
