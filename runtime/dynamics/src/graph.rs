//! The energy graph of an open chain (paper section 2.2.1, Figures 3, 7 and 8).
//!
//! G_p (forces / positions) and G_r (torques / angular velocities) share this topology.
//! Vertices, in the row order of Figure 8: `O0, C_{0,1}, C_1, C_{1,2}, C_2, ..., C_{n-1,n}, C_n`
//! (vertex `2i-1` is the contact point `C_{i-1,i}`, vertex `2i` the mass centre `C_i`, 1-based).
//!
//! Edges, numbered as in the paper:
//! * branches `1..=2n`: branch `k` runs `O0 -> vertex k` (odd: to a contact point, even: to a mass
//!   centre, carrying the D'Alembert force/torque);
//! * reaction chords `2n+1..=4n-1`: chord `2n+2i-1` runs `C_i -> C_{i-1,i}`, chord `2n+2i` runs
//!   `C_i -> C_{i,i+1}` (the reaction through variables, the joint across variables);
//! * external chords, one per body, `O0 -> C_i` (the green-framed numbers of Figure 3, printed with
//!   the number `2i` of the branch they share their ends with; here numbered `4n-1+i`).
//!
//! The incidence entry is `+1` where an edge leaves a vertex and `-1` where it enters.
//!
//! ## Deviations from the printed paper (each pinned by a test in `tests/figure8.rs`)
//! * Figure 8, row `C_{2,3}`, marks edges 9 and 10; every column of an incidence matrix holds one
//!   `+1` and one `-1`, and edge 9 already enters `C_{1,2}`: the row must mark edges 10 and 11.
//! * (4) defines `P` as `2n x 2n` and invertible, but the graph has only `2n - 1` reaction chords:
//!   the chord block `P` is `2n x (2n-1)`. The missing unknown is the base force on branch 1 (the
//!   paper's remark "only F_1 != 0"). With branch 1 moved to the unknowns the square matrix
//!   `P^ = [branch-1 column | P]` is upper bidiagonal, `P^(r,r) = P^(r,r+1) = (-1)^r`, and (4) is
//!   `-P^`. Its inverse is upper triangular with `P^-1(r,c) = (-1)^r` for `c >= r`.
//! * (3) stacks `P` over `E`; by the dimensions in (2) they stand side by side: `V_c = -[P E]`.
//! * (5) is garbled; from Figure 8, `E` (`2n x n`) has `-1` at row `C_i`, column `i`.
//! * (17), (18), (31), (32), (34) put the mass centres at odd positions (`diag(m_1, 0, m_2, ...)`);
//!   Figure 8 puts them at even rows. We use Figure 8's numbering throughout, and `P*` of (21) then
//!   keeps the mass-centre rows of `P` (the connection moments `rho x F` act on bodies, not on the
//!   massless contact points).

use nalgebra::DMatrix;
use std::fmt::Write as _;

/// What a vertex stands for (indices 1-based as in the paper).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Vertex {
    /// `O0`, the origin of the base frame (the graph's root).
    Root,
    /// `C_{i-1,i}`, the contact point of link i-1 with joint i.
    Contact(usize),
    /// `C_i`, the mass centre of link i.
    MassCentre(usize),
}

impl Vertex {
    pub fn label(&self) -> String {
        match self {
            Vertex::Root => "O0".into(),
            Vertex::Contact(i) => format!("C{},{}", i - 1, i),
            Vertex::MassCentre(i) => format!("C{i}"),
        }
    }
}

/// Class of an edge.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum EdgeKind {
    /// Tree edge from `O0` (black and blue in Figure 3).
    Branch,
    /// Joint reaction (red).
    ReactionChord,
    /// External force / torque on a mass centre (green).
    ExternalChord,
}

/// One edge: `tail -> head` (vertex indices into [`EnergyGraph::vertices`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Edge {
    /// The paper's number (external chords: `4n-1+i`; [`Edge::label`] prints the paper's `[2i]`).
    pub number: usize,
    pub kind: EdgeKind,
    pub tail: usize,
    pub head: usize,
}

impl Edge {
    /// The label printed in Figure 8: the number, external chords as `[2i]`.
    pub fn label(&self, n: usize) -> String {
        match self.kind {
            EdgeKind::ExternalChord => format!("[{}]", 2 * (self.number - (4 * n - 1))),
            _ => self.number.to_string(),
        }
    }
}

/// The energy graph of an n-joint chain.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct EnergyGraph {
    pub n: usize,
    pub vertices: Vec<Vertex>,
    /// Branches `1..=2n`, then reaction chords `2n+1..=4n-1`, then the `n` external chords.
    pub edges: Vec<Edge>,
}

impl EnergyGraph {
    /// The graph of Figure 3 for `n >= 1` joints.
    pub fn new(n: usize) -> Self {
        assert!(n >= 1, "an energy graph needs at least one joint");
        let mut vertices = vec![Vertex::Root];
        for i in 1..=n {
            vertices.push(Vertex::Contact(i));
            vertices.push(Vertex::MassCentre(i));
        }
        let mut edges = Vec::with_capacity(5 * n - 1);
        for k in 1..=2 * n {
            edges.push(Edge {
                number: k,
                kind: EdgeKind::Branch,
                tail: 0,
                head: k,
            });
        }
        for k in 1..2 * n {
            // chord 2n+k: k = 2i-1 runs C_i -> C_{i-1,i}; k = 2i runs C_i -> C_{i,i+1}
            let (tail, head) = if k % 2 == 1 { (k + 1, k) } else { (k, k + 1) };
            edges.push(Edge {
                number: 2 * n + k,
                kind: EdgeKind::ReactionChord,
                tail,
                head,
            });
        }
        for i in 1..=n {
            edges.push(Edge {
                number: 4 * n - 1 + i,
                kind: EdgeKind::ExternalChord,
                tail: 0,
                head: 2 * i,
            });
        }
        EnergyGraph { n, vertices, edges }
    }

    /// Number of vertices `v = 2n + 1`.
    pub fn vertex_count(&self) -> usize {
        self.vertices.len()
    }

    /// Number of edges `sigma = 5n - 1`.
    pub fn edge_count(&self) -> usize {
        self.edges.len()
    }

    /// The full incidence matrix (Figure 8): rows = vertices incl. `O0`, columns = edges.
    pub fn incidence(&self) -> DMatrix<f64> {
        let mut a = DMatrix::zeros(self.vertex_count(), self.edge_count());
        for (j, e) in self.edges.iter().enumerate() {
            a[(e.tail, j)] = 1.0;
            a[(e.head, j)] = -1.0;
        }
        a
    }

    /// The incidence without the root row (the rows used by the cut-set equations).
    pub fn reduced_incidence(&self) -> DMatrix<f64> {
        self.incidence().rows(1, 2 * self.n).into_owned()
    }

    fn block(&self, kind: EdgeKind) -> DMatrix<f64> {
        let d = self.reduced_incidence();
        let cols: Vec<usize> = (0..self.edge_count())
            .filter(|&j| self.edges[j].kind == kind)
            .collect();
        d.select_columns(cols.iter())
    }

    /// `U_b` (`2n x 2n` unit matrix): Figure 8 shows `-U_b` in the branch columns.
    pub fn u_b(&self) -> DMatrix<f64> {
        -self.block(EdgeKind::Branch)
    }

    /// `P`: the reaction-chord columns of the reduced incidence, `2n x (2n-1)`.
    pub fn p(&self) -> DMatrix<f64> {
        self.block(EdgeKind::ReactionChord)
    }

    /// `E`: the external-chord columns of the reduced incidence, `2n x n`.
    pub fn e(&self) -> DMatrix<f64> {
        self.block(EdgeKind::ExternalChord)
    }

    /// `U_c`: unit matrix of the order of the number of chords (`3n - 1`).
    pub fn u_c(&self) -> DMatrix<f64> {
        DMatrix::identity(3 * self.n - 1, 3 * self.n - 1)
    }

    /// `V_c = -[P E]`, so that the cut-set equations read `[U_b V_c] [Y_b; Y_c] = 0` (2), (8).
    pub fn v_c(&self) -> DMatrix<f64> {
        let mut v = DMatrix::zeros(2 * self.n, 3 * self.n - 1);
        v.columns_mut(0, 2 * self.n - 1).copy_from(&(-self.p()));
        v.columns_mut(2 * self.n - 1, self.n)
            .copy_from(&(-self.e()));
        v
    }

    /// `V_b = -V_c^T` (10): circuit equations `[V_b U_c] [X_b; X_c] = 0` (7), (9).
    pub fn v_b(&self) -> DMatrix<f64> {
        -self.v_c().transpose()
    }

    /// `P^ = [branch-1 column | P]`, `2n x 2n`, invertible: the cut-set matrix with the base force
    /// (branch 1) among the unknowns. `-P^` is the matrix printed as (4).
    pub fn p_hat(&self) -> DMatrix<f64> {
        let d = self.reduced_incidence();
        let mut p = DMatrix::zeros(2 * self.n, 2 * self.n);
        p.column_mut(0).copy_from(&d.column(0));
        p.columns_mut(1, 2 * self.n - 1).copy_from(&self.p());
        p
    }

    /// `P*` (21): `P` restricted to the mass-centre rows (contact-point rows zeroed), the matrix
    /// that carries the connection terms of (19)-(20).
    pub fn p_star(&self) -> DMatrix<f64> {
        let mut p = self.p();
        for r in (0..2 * self.n).step_by(2) {
            p.row_mut(r).fill(0.0);
        }
        p
    }

    /// The incidence table as text (Figure 8 layout).
    pub fn table(&self) -> String {
        let a = self.incidence();
        let mut s = String::new();
        let _ = write!(s, "{:>8}", "");
        for e in &self.edges {
            let _ = write!(s, "{:>5}", e.label(self.n));
        }
        s.push('\n');
        for (r, v) in self.vertices.iter().enumerate() {
            let _ = write!(s, "{:>8}", v.label());
            for j in 0..self.edge_count() {
                let _ = write!(s, "{:>5}", a[(r, j)] as i32);
            }
            s.push('\n');
        }
        s
    }

    /// Graphviz DOT: branches black/blue, reaction chords red, external chords green.
    pub fn to_dot(&self) -> String {
        let mut s = String::from("digraph energy_graph {\n  rankdir=LR;\n  node [shape=circle];\n");
        for (i, v) in self.vertices.iter().enumerate() {
            let _ = writeln!(s, "  v{i} [label=\"{}\"];", v.label());
        }
        for e in &self.edges {
            let color = match e.kind {
                EdgeKind::Branch if e.number % 2 == 0 => "black",
                EdgeKind::Branch => "blue",
                EdgeKind::ReactionChord => "red",
                EdgeKind::ExternalChord => "green",
            };
            let style = if e.kind == EdgeKind::Branch {
                "solid"
            } else {
                "dashed"
            };
            let _ = writeln!(
                s,
                "  v{} -> v{} [label=\"{}\", color={color}, fontcolor={color}, style={style}];",
                e.tail,
                e.head,
                e.label(self.n)
            );
        }
        s.push_str("}\n");
        s
    }
}
