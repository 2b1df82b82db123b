//! The control-loop digraph and its reachability matrix (thesis §3.4–3.6,
//! Eqs. 3.3–3.4): non-data-based root-cause diagnosis of plant-wide
//! oscillations.
//!
//! Nodes are control loops; an edge i → j is a *direct interaction*: the op
//! of loop i acts on the pv of loop j without going through the op of any
//! other loop (§3.5.1). The adjacency matrix X has X(i, j) = 1 for an edge
//! i → j (§3.4); in a control-loop digraph the diagonal is 1 too, "the OP of
//! a controller will affect the PV of the loop itself first" (§3.5.2,
//! [`Diagonal::Ones`]). X^k counts the k-step edge sequences
//! ([`Digraph::power`]), and the reachability matrix
//!
//!   R = (X + X² + … + X^N)^#   (Eq. 3.4, ^# the Boolean equivalent of Eq. 3.3)
//!
//! says whether any directed path leads from i to j ([`Digraph::reachability`],
//! computed by Warshall's Boolean closure). If an oscillation started in one
//! loop, that loop's row of R covers every loop found oscillating: those are
//! the root-cause candidates of §3.5.4 and §3.6.2
//! ([`Digraph::root_cause_candidates`]). Without data, the rows with the most
//! ones are the loops of widest influence (§3.5.2, [`Digraph::influence`],
//! [`Digraph::sources`]). Choices (diagonal, ordering of candidates, the
//! two-tank edge list) are in `docs/topology.md`.
//!
//! ```
//! use forensics::diag::topology::{Diagonal, Digraph};
//! // FC1 → LC1 (level cascade, both ways), LC1 → LC2, LC1 → TC1; PC1 alone.
//! let names = ["FC1", "LC1", "LC2", "TC1", "PC1"].map(String::from).to_vec();
//! let g = Digraph::new(names, &[(0, 1), (1, 0), (1, 2), (1, 3)], Diagonal::Ones);
//! let r = g.reachability();
//! assert!(r.get(0, 3) && !r.get(3, 0) && !r.get(0, 4));
//! // LC2 and TC1 oscillate: every loop that reaches both, tightest reach first.
//! assert_eq!(g.root_cause_candidates(&[2, 3]), vec![0, 1]);
//! assert_eq!(g.sources(), Vec::<usize>::new()); // nobody reaches PC1
//! ```

use serde::Serialize;

use crate::error::{Error, Result};
use crate::plant::{DiagonalSpec, PlantFile};

/// What the diagonal of the adjacency matrix holds.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Diagonal {
    /// Ones: a loop's op acts on its own pv first (control-loop digraph,
    /// §3.5.2; the errata's choice for control loops).
    Ones,
    /// Zeros, plus any self-edges given explicitly (the plain digraph of
    /// §3.4, Figure 3.3).
    Zeros,
}

/// A square 0/1 matrix over named nodes, as written to JSON:
/// `{"nodes": [...], "matrix": [[0|1, ...], ...]}`, row i = from node i.
#[derive(Debug, Clone, PartialEq, Eq, Serialize)]
pub struct Adjacency {
    /// Node names, in matrix order.
    pub nodes: Vec<String>,
    /// matrix\[i\]\[j\] = 1 when there is an edge i → j (X of §3.4).
    pub matrix: Vec<Vec<u8>>,
}

/// The reachability matrix R of Eq. 3.4 over named nodes, as written to JSON:
/// `{"nodes": [...], "matrix": [[0|1, ...], ...]}` (a fixed contract).
#[derive(Debug, Clone, PartialEq, Eq, Serialize)]
pub struct Reachability {
    /// Node names, in matrix order.
    pub nodes: Vec<String>,
    /// matrix\[i\]\[j\] = 1 when a directed path of length ≥ 1 leads from i to j.
    pub matrix: Vec<Vec<u8>>,
}

impl Adjacency {
    /// X(i, j) ≠ 0.
    ///
    /// # Panics
    /// If i or j is not a node index.
    pub fn get(&self, i: usize, j: usize) -> bool {
        self.matrix[i][j] != 0
    }
}

impl Reachability {
    /// R(i, j) ≠ 0: node i reaches node j.
    ///
    /// # Panics
    /// If i or j is not a node index.
    pub fn get(&self, i: usize, j: usize) -> bool {
        self.matrix[i][j] != 0
    }
}

/// How far one loop reaches (a row of R, §3.5.2), for ranking without data.
#[derive(Debug, Clone, PartialEq, Eq, Serialize)]
pub struct Influence {
    /// Node index.
    pub node: usize,
    /// Loop name.
    pub name: String,
    /// Number of *other* nodes it reaches (R(i, j) = 1, j ≠ i).
    pub reach: usize,
    /// Their names, in node order.
    pub reaches: Vec<String>,
}

/// A root-cause candidate with what else it would disturb (§3.5.4).
#[derive(Debug, Clone, PartialEq, Eq, Serialize)]
pub struct Candidate {
    /// Node index.
    pub node: usize,
    /// Loop name.
    pub name: String,
    /// Loops it reaches that were *not* found oscillating, in node order,
    /// itself included when it is not oscillating: the fewer, the better the
    /// candidate explains the observed pattern.
    pub also_reaches: Vec<String>,
}

/// An interaction implied by an MPC application (`[digraph] mpc_edges`):
/// node indices into the plant's loops.
#[derive(Debug, Clone, PartialEq, Eq, Serialize)]
pub struct ImpliedEdge {
    /// Loop index whose op acts (through the application's CVs).
    pub from: usize,
    /// Loop index whose set point the application moves.
    pub to: usize,
    /// The application.
    pub app: String,
}

/// The edges an MPC application adds to the control-loop digraph: it moves
/// the set point of every MV loop (the loop whose `sp` is the MV) from its
/// CVs, on which every MV loop acts, so each MV loop reaches every other
/// one; a loop whose pv is a CV reaches them all too. Directed, without
/// self-edges; each pair once per application.
pub fn mpc_edges(plant: &PlantFile) -> Vec<ImpliedEdge> {
    let mut out: Vec<ImpliedEdge> = Vec::new();
    for app in &plant.mpc {
        let mvs: Vec<usize> =
            app.mv.iter().filter_map(|m| plant.loops.iter().position(|l| l.sp.as_deref() == Some(m.sp.as_str()))).collect();
        let cvs: Vec<usize> = app.cv.iter().filter_map(|c| plant.loops.iter().position(|l| l.pv == c.pv)).collect();
        for &from in mvs.iter().chain(&cvs) {
            for &to in &mvs {
                if from != to && !out.iter().any(|e| e.from == from && e.to == to) {
                    out.push(ImpliedEdge { from, to, app: app.name.clone() });
                }
            }
        }
    }
    out
}

/// A digraph on named nodes: the control-loop digraph of §3.5 or the plain
/// digraph of §3.4.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Digraph {
    nodes: Vec<String>,
    diagonal: Diagonal,
    /// Row-major n × n, 0 or 1.
    x: Vec<u8>,
    /// Row-major n × n reachability (Eq. 3.4), computed once.
    r: Vec<u8>,
}

impl Digraph {
    /// A digraph with `nodes` and directed `edges` (from, to) given as node
    /// indices. With [`Diagonal::Ones`] every X(i, i) is 1; with
    /// [`Diagonal::Zeros`] only explicit self-edges (i, i) set it. Repeated
    /// edges count once (X is 0/1).
    ///
    /// # Panics
    /// If an edge names an index ≥ `nodes.len()` or two nodes share a name
    /// (caller bugs; [`Digraph::from_plant`] checks names and returns errors).
    #[track_caller]
    pub fn new(nodes: Vec<String>, edges: &[(usize, usize)], diagonal: Diagonal) -> Digraph {
        let n = nodes.len();
        for (i, a) in nodes.iter().enumerate() {
            assert!(!nodes[..i].contains(a), "duplicate node name '{a}'");
        }
        let mut x = vec![0u8; n * n];
        for &(i, j) in edges {
            assert!(i < n && j < n, "edge ({i}, {j}) outside the {n} nodes");
            x[i * n + j] = 1;
        }
        if diagonal == Diagonal::Ones {
            for i in 0..n {
                x[i * n + i] = 1;
            }
        }
        let r = warshall(&x, n);
        Digraph { nodes, diagonal, x, r }
    }

    /// The control-loop digraph of a plant file (§3.5): nodes are its loops
    /// in file order, edges its `edges` (op of `from` acts on pv of `to`),
    /// ones on the diagonal.
    ///
    /// # Errors
    /// [`Error::Plant`] naming the key (`edges[2].to`) for an edge whose loop
    /// is not in `loops`, or (`loops[3].name`) for a duplicate loop name;
    /// plant validation rejects both already.
    pub fn from_plant(plant: &PlantFile) -> Result<Digraph> {
        let nodes: Vec<String> = plant.loops.iter().map(|l| l.name.clone()).collect();
        for (i, a) in nodes.iter().enumerate() {
            if let Some(j) = nodes[..i].iter().position(|b| b == a) {
                return Err(Error::Plant {
                    key: format!("loops[{i}].name"),
                    detail: format!("duplicate loop name '{a}' (also loops[{j}]); the control-loop digraph needs unique names"),
                });
            }
        }
        let find = |i: usize, key: &str, name: &str| {
            nodes.iter().position(|n| n == name).ok_or_else(|| Error::Plant {
                key: format!("edges[{i}].{key}"),
                detail: format!("unknown loop '{name}' in the control-loop digraph; use the name of a loop in [[loops]]"),
            })
        };
        let mut edges = plant
            .edges
            .iter()
            .enumerate()
            .map(|(i, e)| Ok((find(i, "from", &e.from)?, find(i, "to", &e.to)?)))
            .collect::<Result<Vec<_>>>()?;
        if plant.digraph.mpc_edges {
            edges.extend(mpc_edges(plant).into_iter().map(|e| (e.from, e.to)));
        }
        let diagonal = match plant.digraph.diagonal {
            DiagonalSpec::Ones => Diagonal::Ones,
            DiagonalSpec::Zeros => Diagonal::Zeros,
        };
        Ok(Digraph::new(nodes, &edges, diagonal))
    }

    /// Whether any edge joins two different nodes (the diagonal aside): with
    /// none, reachability cannot narrow anything down.
    pub fn has_edges(&self) -> bool {
        let n = self.nodes.len();
        (0..n).any(|i| (0..n).any(|j| i != j && self.x[i * n + j] != 0))
    }

    /// Number of nodes N.
    pub fn len(&self) -> usize {
        self.nodes.len()
    }

    /// No nodes at all.
    pub fn is_empty(&self) -> bool {
        self.nodes.is_empty()
    }

    /// Node names, in matrix order.
    pub fn nodes(&self) -> &[String] {
        &self.nodes
    }

    /// The diagonal convention it was built with.
    pub fn diagonal(&self) -> Diagonal {
        self.diagonal
    }

    /// Index of the node called `name`.
    pub fn index_of(&self, name: &str) -> Option<usize> {
        self.nodes.iter().position(|n| n == name)
    }

    /// The adjacency matrix X (§3.4): X(i, j) = 1 for an edge i → j.
    pub fn adjacency(&self) -> Adjacency {
        Adjacency { nodes: self.nodes.clone(), matrix: rows(&self.x, self.len()) }
    }

    /// X^k: entry (i, j) is the number of k-step edge sequences from i to j
    /// (§3.4). X⁰ = I. Counts saturate at `u64::MAX` instead of overflowing
    /// (with ones on the diagonal they grow like N^k).
    pub fn power(&self, k: u32) -> Vec<Vec<u64>> {
        let n = self.len();
        let x: Vec<u64> = self.x.iter().map(|&v| u64::from(v)).collect();
        let mut p: Vec<u64> = (0..n * n).map(|e| u64::from(e / n == e % n)).collect();
        for _ in 0..k {
            let mut q = vec![0u64; n * n];
            for i in 0..n {
                for l in 0..n {
                    let a = p[i * n + l];
                    if a == 0 {
                        continue;
                    }
                    for j in 0..n {
                        if x[l * n + j] != 0 {
                            q[i * n + j] = q[i * n + j].saturating_add(a.saturating_mul(x[l * n + j]));
                        }
                    }
                }
            }
            p = q;
        }
        p.chunks(n.max(1)).take(n).map(<[u64]>::to_vec).collect()
    }

    /// The reachability matrix R = (X + X² + … + X^N)^# (Eqs. 3.3–3.4).
    ///
    /// Computed as the transitive closure of X^# by Warshall's algorithm
    /// (O(N³) Boolean operations, no counts that can overflow): a path of
    /// any length ≥ 1 from i to j exists iff one of length ≤ N does, which
    /// is what the sum of powers up to X^N records. With ones on the
    /// diagonal R(i, i) = 1; with zeros, only for nodes on a cycle.
    pub fn reachability(&self) -> Reachability {
        Reachability { nodes: self.nodes.clone(), matrix: rows(&self.r, self.len()) }
    }

    /// R(i, j): a directed path of length ≥ 1 leads from i to j.
    ///
    /// # Panics
    /// If i or j is not a node index.
    pub fn reaches(&self, i: usize, j: usize) -> bool {
        let n = self.len();
        assert!(i < n && j < n, "node ({i}, {j}) outside the {n} nodes");
        self.r[i * n + j] != 0
    }

    /// The root-cause candidates for an oscillation seen in the loops
    /// `oscillating` (§3.5.4, §3.6.2): "the only loops that can reach all
    /// the detected oscillatory loops", i.e. nodes i with R(i, o) = 1 for
    /// every oscillating o ≠ i. A node always covers itself, whatever the
    /// diagonal: the root cause need not be on a cycle to oscillate.
    ///
    /// Ordered by the number of non-oscillating loops they also reach,
    /// fewest first, then by name. The tighter the reach, the better the
    /// candidate explains the pattern: a source that would disturb many
    /// quiet loops is less likely. A candidate that is not oscillating
    /// itself counts as one such loop (its op acts on its own pv first,
    /// §3.5.2). Repeated indices count once; an empty
    /// `oscillating` gives no candidates (nothing to explain).
    ///
    /// # Panics
    /// If an index in `oscillating` is not a node index.
    #[track_caller]
    pub fn root_cause_candidates(&self, oscillating: &[usize]) -> Vec<usize> {
        self.root_causes(oscillating).into_iter().map(|c| c.node).collect()
    }

    /// [`root_cause_candidates`](Self::root_cause_candidates) with names and
    /// the non-oscillating loops each would also disturb (serialisable
    /// findings), in the same order.
    ///
    /// # Panics
    /// If an index in `oscillating` is not a node index.
    #[track_caller]
    pub fn root_causes(&self, oscillating: &[usize]) -> Vec<Candidate> {
        let n = self.len();
        let mut osc = vec![false; n];
        for &o in oscillating {
            assert!(o < n, "oscillating loop {o} outside the {n} nodes");
            osc[o] = true;
        }
        if !osc.contains(&true) {
            return Vec::new();
        }
        let mut out: Vec<Candidate> = (0..n)
            .filter(|&i| (0..n).all(|o| !osc[o] || o == i || self.r[i * n + o] != 0))
            .map(|i| Candidate {
                node: i,
                name: self.nodes[i].clone(),
                also_reaches: (0..n).filter(|&j| !osc[j] && (j == i || self.r[i * n + j] != 0)).map(|j| self.nodes[j].clone()).collect(),
            })
            .collect();
        out.sort_by(|a, b| a.also_reaches.len().cmp(&b.also_reaches.len()).then_with(|| a.name.cmp(&b.name)));
        out
    }

    /// Every node ranked by its reach (no data needed, §3.5.2: "the row of
    /// 1's … is an indication of the reach or the influence of that
    /// controller"): most other nodes reached first, ties by name.
    pub fn influence(&self) -> Vec<Influence> {
        let n = self.len();
        let mut out: Vec<Influence> = (0..n)
            .map(|i| {
                let reaches: Vec<String> = (0..n).filter(|&j| j != i && self.r[i * n + j] != 0).map(|j| self.nodes[j].clone()).collect();
                Influence { node: i, name: self.nodes[i].clone(), reach: reaches.len(), reaches }
            })
            .collect();
        out.sort_by(|a, b| b.reach.cmp(&a.reach).then_with(|| a.name.cmp(&b.name)));
        out
    }

    /// Nodes that reach every other node (a full row of R apart from,
    /// with [`Diagonal::Zeros`], its own entry), in node order: the loops
    /// that could disturb the whole plant (FC1 and LC1 of §3.5.2). Empty
    /// when no node reaches all (then see [`influence`](Self::influence)).
    pub fn sources(&self) -> Vec<usize> {
        let n = self.len();
        (0..n).filter(|&i| (0..n).all(|j| j == i || self.r[i * n + j] != 0)).collect()
    }
}

/// Transitive closure of the 0/1 matrix `x` (Warshall 1962): after step l,
/// r(i, j) = 1 iff a path i → j exists with intermediate nodes in 0 … l.
fn warshall(x: &[u8], n: usize) -> Vec<u8> {
    let mut r = x.to_vec();
    for l in 0..n {
        for i in 0..n {
            if r[i * n + l] == 0 {
                continue;
            }
            for j in 0..n {
                if r[l * n + j] != 0 {
                    r[i * n + j] = 1;
                }
            }
        }
    }
    r
}

fn rows(m: &[u8], n: usize) -> Vec<Vec<u8>> {
    (0..n).map(|i| m[i * n..(i + 1) * n].to_vec()).collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};

    fn names(n: usize) -> Vec<String> {
        (0..n).map(|i| format!("N{i:02}")).collect()
    }

    /// (X + … + X^N)^# straight from the definition, Eq. 3.4.
    fn boolean_sum_of_powers(g: &Digraph) -> Vec<Vec<u8>> {
        let n = g.len();
        let mut s = vec![vec![0u8; n]; n];
        for k in 1..=n as u32 {
            for (row, prow) in s.iter_mut().zip(g.power(k)) {
                for (e, p) in row.iter_mut().zip(prow) {
                    *e |= u8::from(p != 0);
                }
            }
        }
        s
    }

    #[test]
    fn warshall_equals_boolean_sum_of_powers() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(33);
        for trial in 0..200 {
            let n = rng.random_range(1..=9);
            let p = rng.random_range(0.05..0.5);
            let edges: Vec<(usize, usize)> = (0..n * n).filter(|_| rng.random_bool(p)).map(|e| (e / n, e % n)).collect();
            let diagonal = if trial % 2 == 0 { Diagonal::Ones } else { Diagonal::Zeros };
            let g = Digraph::new(names(n), &edges, diagonal);
            assert_eq!(g.reachability().matrix, boolean_sum_of_powers(&g), "trial {trial}: {edges:?}");
        }
    }

    #[test]
    fn powers_count_edge_sequences() {
        // a → b, a → c, b → d, c → d: two 2-step sequences a → d.
        let g = Digraph::new(names(4), &[(0, 1), (0, 2), (1, 3), (2, 3)], Diagonal::Zeros);
        assert_eq!(g.power(0), vec![vec![1, 0, 0, 0], vec![0, 1, 0, 0], vec![0, 0, 1, 0], vec![0, 0, 0, 1]]);
        assert_eq!(g.power(1).iter().map(|r| r.iter().map(|&v| v as u8).collect()).collect::<Vec<Vec<u8>>>(), g.adjacency().matrix);
        assert_eq!(g.power(2)[0], vec![0, 0, 0, 2]);
        assert!(g.power(3).iter().flatten().all(|&v| v == 0));
    }

    #[test]
    fn power_saturates() {
        // Complete digraph with ones on the diagonal: X^k = N^{k−1} everywhere.
        let n = 16;
        let edges: Vec<(usize, usize)> = (0..n * n).map(|e| (e / n, e % n)).collect();
        let g = Digraph::new(names(n), &edges, Diagonal::Ones);
        assert_eq!(g.power(3)[0][0], 256);
        assert_eq!(g.power(40)[2][5], u64::MAX); // 16^39 > 2^64
    }

    #[test]
    fn candidates_cover_the_oscillating_set_and_rank_by_tight_reach() {
        // Chain 0 → 1 → 2 → 3, ones on the diagonal.
        let g = Digraph::new(names(4), &[(0, 1), (1, 2), (2, 3)], Diagonal::Ones);
        assert_eq!(g.root_cause_candidates(&[2, 3]), vec![2, 1, 0]);
        assert_eq!(g.root_cause_candidates(&[1]), vec![1, 0]);
        assert_eq!(g.root_cause_candidates(&[3, 3, 0]), vec![0]);
        assert!(g.root_cause_candidates(&[]).is_empty());
        let c = g.root_causes(&[2, 3]);
        assert!(c[0].also_reaches.is_empty());
        assert_eq!(c[2].also_reaches, vec!["N00".to_string(), "N01".to_string()]);
        assert_eq!(g.sources(), vec![0]);
        let inf = g.influence();
        assert_eq!(inf.iter().map(|i| (i.node, i.reach)).collect::<Vec<_>>(), vec![(0, 3), (1, 2), (2, 1), (3, 0)]);
        // Zeros on the diagonal: a node still covers itself.
        let z = Digraph::new(names(4), &[(0, 1), (1, 2), (2, 3)], Diagonal::Zeros);
        assert!(!z.reaches(2, 2));
        assert_eq!(z.root_cause_candidates(&[2, 3]), vec![2, 1, 0]);
    }

    #[test]
    fn ties_are_broken_by_name() {
        // B ↔ A (a cascade) both reach C.
        let nodes = ["B", "A", "C"].map(String::from).to_vec();
        let g = Digraph::new(nodes, &[(0, 1), (1, 0), (1, 2)], Diagonal::Ones);
        assert_eq!(g.root_cause_candidates(&[2]), vec![2, 1, 0]);
        assert_eq!(g.root_cause_candidates(&[0, 2]), vec![1, 0]);
        assert_eq!(g.sources(), vec![0, 1]);
        assert_eq!(g.influence()[0].name, "A");
    }

    #[test]
    fn reachability_serialises_as_nodes_and_matrix() {
        let g = Digraph::new(["a", "b"].map(String::from).to_vec(), &[(0, 1)], Diagonal::Zeros);
        let j = serde_json::to_string(&g.reachability()).unwrap();
        assert_eq!(j, r#"{"nodes":["a","b"],"matrix":[[0,1],[0,0]]}"#);
        let j = serde_json::to_string(&g.adjacency()).unwrap();
        assert_eq!(j, r#"{"nodes":["a","b"],"matrix":[[0,1],[0,0]]}"#);
    }

    #[test]
    fn from_plant_rejects_unknown_loops() {
        use crate::plant::{Edge, Loop};
        let mut file = PlantFile::default();
        for n in ["FC1", "LC1"] {
            file.loops.push(Loop { name: n.into(), pv: format!("{n}.pv"), ..Loop::default() });
        }
        file.edges.push(Edge { from: "FC1".into(), to: "LC1".into() });
        let g = Digraph::from_plant(&file).unwrap();
        assert_eq!(g.adjacency().matrix, vec![vec![1, 1], vec![0, 1]]);
        assert_eq!(g.diagonal(), Diagonal::Ones);
        file.edges.push(Edge { from: "LC1".into(), to: "XX9".into() });
        let e = Digraph::from_plant(&file).unwrap_err();
        assert!(e.to_string().contains("edges[1].to") && e.to_string().contains("XX9"), "{e}");
        let empty = Digraph::from_plant(&PlantFile::default()).unwrap();
        assert!(empty.is_empty() && empty.reachability().matrix.is_empty() && empty.power(2).is_empty());
    }
}
