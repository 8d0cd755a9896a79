//! Graph algorithms on bus indices, written once for every stage that needs them: a union-find
//! (islands, converter groups, voltage levels, start voltages, the generator's spanning tree), a
//! compressed adjacency, component numbering, and the bridges of a graph with per-subtree counts
//! (which lines a PFC cannot control).
//!
//! Everything here works on plain `usize` vertex indices and edge lists; callers map their typed
//! indices in and out. No algorithm is worse than O(vertices + edges) (union-find: amortized
//! inverse Ackermann).

/// A union-find over `0..n` with path halving. `union(a, b)` hangs `a`'s root under `b`'s, so the
/// structure (and everything computed from root identities) is deterministic.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct UnionFind {
    parent: Vec<usize>,
}

impl UnionFind {
    /// `n` singletons.
    pub fn new(n: usize) -> Self {
        UnionFind {
            parent: (0..n).collect(),
        }
    }

    /// The root of `a`'s set.
    #[inline]
    pub fn find(&mut self, mut a: usize) -> usize {
        while self.parent[a] != a {
            self.parent[a] = self.parent[self.parent[a]];
            a = self.parent[a];
        }
        a
    }

    /// Joins the sets of `a` and `b`; false if they were already one.
    #[inline]
    pub fn union(&mut self, a: usize, b: usize) -> bool {
        let (ra, rb) = (self.find(a), self.find(b));
        self.parent[ra] = rb;
        ra != rb
    }

    /// The root of every element.
    pub fn roots(&mut self) -> Vec<usize> {
        (0..self.parent.len()).map(|k| self.find(k)).collect()
    }
}

/// The sets of `n` vertices joined by `edges`, numbered from 1 in order of their first vertex;
/// `None` for a vertex `keep` leaves out (it joins nothing and gets no number).
pub fn components(
    n: usize,
    edges: impl IntoIterator<Item = (usize, usize)>,
    keep: impl Fn(usize) -> bool,
) -> Vec<Option<usize>> {
    let mut sets = UnionFind::new(n);
    for (a, b) in edges {
        sets.union(a, b);
    }
    let mut number = vec![0usize; n];
    let mut next = 0;
    (0..n)
        .map(|v| {
            if !keep(v) {
                return None;
            }
            let r = sets.find(v);
            if number[r] == 0 {
                next += 1;
                number[r] = next;
            }
            Some(number[r])
        })
        .collect()
}

/// Compressed adjacency: for each vertex, its `(neighbour, edge)` pairs, in edge order.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct Adjacency {
    ptr: Vec<usize>,
    adj: Vec<(usize, usize)>,
}

impl Adjacency {
    /// The adjacency of `n` vertices; edge `e` is `ends[e]`, `None` for an edge that joins nothing
    /// (it keeps its number).
    pub fn new(n: usize, ends: &[Option<(usize, usize)>]) -> Self {
        let mut ptr = vec![0usize; n + 1];
        for &(a, b) in ends.iter().flatten() {
            ptr[a + 1] += 1;
            ptr[b + 1] += 1;
        }
        for k in 0..n {
            ptr[k + 1] += ptr[k];
        }
        let mut fill = ptr.clone();
        let mut adj = vec![(0usize, 0usize); ptr[n]];
        for (e, &(a, b)) in ends
            .iter()
            .enumerate()
            .filter_map(|(e, x)| x.as_ref().map(|x| (e, x)))
        {
            adj[fill[a]] = (b, e);
            fill[a] += 1;
            adj[fill[b]] = (a, e);
            fill[b] += 1;
        }
        Adjacency { ptr, adj }
    }

    /// Number of vertices.
    pub fn len(&self) -> usize {
        self.ptr.len().saturating_sub(1)
    }

    /// True when there are no vertices.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// The `(neighbour, edge)` pairs of `v`.
    pub fn neighbours(&self, v: usize) -> &[(usize, usize)] {
        &self.adj[self.ptr[v]..self.ptr[v + 1]]
    }
}

/// The bridges of a graph (edges whose removal splits a connected part), found by one iterative
/// depth-first search (Tarjan's low-link), with the number of vertices and of *marked* vertices
/// (those that set a voltage: slack or droop buses) in every DFS subtree. O(vertices + edges).
#[derive(Debug, Clone)]
pub struct Bridges {
    /// Discovery time of each vertex.
    disc: Vec<usize>,
    /// Vertices in each vertex's DFS subtree.
    nodes: Vec<usize>,
    /// Marked vertices in each vertex's DFS subtree.
    marked: Vec<usize>,
    /// DFS root of each vertex.
    root: Vec<usize>,
    /// For a bridge among the first `reported` edges: the child end (the side below it).
    bridge_child: Vec<Option<usize>>,
}

impl Bridges {
    /// Searches `adj`; `marked(v)` counts vertex `v`; bridges are recorded for edges
    /// `0..reported` only (the others connect but are never asked about).
    pub fn new(adj: &Adjacency, reported: usize, marked: impl Fn(usize) -> bool) -> Bridges {
        let n = adj.len();
        let mut disc = vec![usize::MAX; n];
        let mut low = vec![0usize; n];
        let mut nodes = vec![1usize; n];
        let mut count: Vec<usize> = (0..n).map(|v| usize::from(marked(v))).collect();
        let mut root = vec![0usize; n];
        let mut bridge_child = vec![None; reported];
        let mut time = 0;
        // Stack frames: (vertex, edge it was entered by, next adjacency position).
        let mut stack: Vec<(usize, usize, usize)> = Vec::new();
        for s in 0..n {
            if disc[s] != usize::MAX {
                continue;
            }
            disc[s] = time;
            low[s] = time;
            time += 1;
            root[s] = s;
            stack.push((s, usize::MAX, 0));
            while let Some(&mut (u, via, ref mut next)) = stack.last_mut() {
                let around = adj.neighbours(u);
                if *next < around.len() {
                    let (w, e) = around[*next];
                    *next += 1;
                    if e == via {
                        continue;
                    }
                    if disc[w] == usize::MAX {
                        disc[w] = time;
                        low[w] = time;
                        time += 1;
                        root[w] = root[u];
                        stack.push((w, e, 0));
                    } else {
                        low[u] = low[u].min(disc[w]);
                    }
                } else {
                    stack.pop();
                    if let Some(&(p, _, _)) = stack.last() {
                        low[p] = low[p].min(low[u]);
                        nodes[p] += nodes[u];
                        count[p] += count[u];
                        if low[u] > disc[p] && via < reported {
                            bridge_child[via] = Some(u);
                        }
                    }
                }
            }
        }
        Bridges {
            disc,
            nodes,
            marked: count,
            root,
            bridge_child,
        }
    }

    /// For a bridge: its child end and the marked vertices below it.
    pub fn split(&self, edge: usize) -> Option<(usize, usize)> {
        self.bridge_child
            .get(edge)
            .copied()
            .flatten()
            .map(|c| (c, self.marked[c]))
    }

    /// Marked vertices in `v`'s connected part.
    pub fn marked_in_part(&self, v: usize) -> usize {
        self.marked[self.root[v]]
    }

    /// The vertices below `child` (`inside`) or the rest of its connected part, in index order.
    pub fn side(&self, child: usize, inside: bool) -> Vec<usize> {
        let (lo, hi) = (self.disc[child], self.disc[child] + self.nodes[child]);
        (0..self.disc.len())
            .filter(|&v| self.root[v] == self.root[child])
            .filter(|&v| (lo..hi).contains(&self.disc[v]) == inside)
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn union_find_and_components() {
        let mut u = UnionFind::new(5);
        assert!(u.union(0, 1));
        assert!(!u.union(1, 0));
        assert!(u.union(3, 4));
        assert_eq!(u.find(0), u.find(1));
        assert_ne!(u.find(0), u.find(3));
        let c = components(5, [(0, 1), (3, 4)], |v| v != 2);
        assert_eq!(c, vec![Some(1), Some(1), None, Some(2), Some(2)]);
    }

    #[test]
    fn bridges_of_a_lollipop() {
        // Triangle 0-1-2, then the bridge 2-3 (edge 3), then 3-4 (edge 4).
        let ends = [
            Some((0, 1)),
            Some((1, 2)),
            Some((2, 0)),
            Some((2, 3)),
            Some((3, 4)),
            None,
        ];
        let adj = Adjacency::new(5, &ends);
        let b = Bridges::new(&adj, 6, |v| v == 0);
        for e in 0..3 {
            assert!(b.split(e).is_none(), "edge {e} is in the triangle");
        }
        let (child, below) = b.split(3).expect("2-3 is a bridge");
        assert_eq!(child, 3);
        assert_eq!(below, 0);
        assert_eq!(b.marked_in_part(4), 1);
        assert_eq!(b.side(3, true), vec![3, 4]);
        assert_eq!(b.side(3, false), vec![0, 1, 2]);
        assert!(b.split(5).is_none());
    }
}
