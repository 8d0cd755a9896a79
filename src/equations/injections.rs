//! The injections of a state: what each bus puts into the grid and what flows through each
//! converter. The solver's balance equations sum these over a group; the limit driver needs the
//! power through a converter for its rating; the post-processing ([`crate::solution::Flows`])
//! reports both. Written once, here.
//!
//! ```text
//! P_calc,b = V_b · I_b                                      (eq. 7, I in branch form)
//! P_ext,b  = P_b^sched(V_b)            for every bus but a group's slack root,
//! P_ext,r  = Σ_{b ∈ group} P_calc,b − Σ_{b ≠ r} P_ext,b      for a slack root r (it balances its group)
//! ```
//!
//! A converter is lossless (eq. 17), so the power through it is what the buses on its far side
//! (away from the group root) draw: the sum of `P_calc − P_ext` over the subtree below it.

use crate::equations::Layout;
use crate::model::ids::Converter;
use crate::network::{Network, Tying};

/// External injections and subtree sums of one state, in reusable buffers.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Injections {
    /// `I_b = (G·V)_b`, branch form.
    pub current: Vec<f64>,
    /// `P_calc,b = V_b · I_b`, what each bus pushes into its lines, pu.
    pub p_calc: Vec<f64>,
    /// `P_ext,b`, the net injection into the grid (+ = generation), pu.
    pub p_ext: Vec<f64>,
    /// Power each bus receives from its converters, summed over the subtree hanging below it.
    through: Vec<f64>,
}

impl Injections {
    /// The injections at bus voltages `v` (a solved state) of `net` laid out by `layout`.
    pub fn new(net: &Network, layout: &Layout, v: &[f64]) -> Injections {
        let mut inj = Injections::default();
        inj.compute(net, layout, v);
        inj
    }

    /// Recomputes the injections at `v` into the same buffers.
    pub fn compute(&mut self, net: &Network, layout: &Layout, v: &[f64]) {
        let n = net.n_bus();
        self.current.clear();
        self.current.resize(n, 0.0);
        net.g.current_into(v, &mut self.current);
        self.p_calc.clear();
        self.p_calc.extend((0..n).map(|i| v[i] * self.current[i]));
        self.p_ext.clear();
        self.p_ext.extend((0..n).map(|i| net.buses[i].scheduled(v[i]).0));
        for (gi, g) in layout.groups.iter().enumerate() {
            if g.fixed_v_pu.is_some() {
                let r = g.root.0;
                let members = layout.members(gi);
                self.p_ext[r] = members.iter().map(|m| self.p_calc[m.0]).sum::<f64>()
                    - members
                        .iter()
                        .filter(|m| m.0 != r)
                        .map(|m| self.p_ext[m.0])
                        .sum::<f64>();
            }
        }
        // Children come after parents in `order`: sum up in reverse.
        self.through.clear();
        self.through
            .extend((0..n).map(|c| self.p_calc[c] - self.p_ext[c]));
        for &c in layout.order.iter().rev() {
            if let Some(t) = layout.parent[c.0] {
                self.through[t.parent.0] += self.through[c.0];
            }
        }
    }

    /// The power through converter `c`, input → output, pu (0 when it is out of service).
    pub fn converter_in_to_out(&self, net: &Network, layout: &Layout, c: Converter) -> f64 {
        let (input, output) = net.converter_terminals(c);
        if net.converter_tying(c) == Tying::Out {
            0.0
        } else if layout.far_terminal(net, c) == output {
            self.through[output.0]
        } else {
            -self.through[input.0]
        }
    }
}
