//! The energy graph of an open chain (paper section 2.2.1, Figures 3, 7 and 8), and of a tree.
//!
//! G_p (forces / positions) and G_r (torques / angular velocities) share this topology.
//! Vertices, in the row order of Figure 8: `O0, C_{p(1),1}, C_1, C_{p(2),2}, C_2, ..., C_n`
//! (vertex `2i-1` is the contact point `C_{p(i),i}` of joint i on its parent body `p(i)`, vertex
//! `2i` the mass centre `C_i`, 1-based; `p(i) = 0` is the base). In a chain `p(i) = i - 1` and the
//! contact points are the paper's `C_{i-1,i}`.
//!
//! Edges, numbered as in the paper:
//! * branches `1..=2n`: branch `k` runs `O0 -> vertex k` (odd: to a contact point, even: to a mass
//!   centre, carrying the D'Alembert force/torque);
//! * reaction chords, from `2n+1`, joint by joint: for a joint on a body, the chord
//!   `C_{p(i)} -> C_{p(i),i}` (the parent's side), then for every joint the chord
//!   `C_i -> C_{p(i),i}` (the joint's own body). The reaction is their through variable, the
//!   joint its across variable. A joint on the base has no parent side: branch `2i-1` carries its
//!   base reaction. A chain (one joint on the base) has `2n-1` chords, numbered as in Figure 3
//!   (chord `2n+2i-1`: `C_i -> C_{i-1,i}`, chord `2n+2i`: `C_i -> C_{i,i+1}`); a tree with `r`
//!   joints on the base has `2n - r`;
//! * external chords, one per body, `O0 -> C_i` (the green-framed numbers of Figure 3, printed with
//!   the number `2i` of the branch they share their ends with; here numbered after the reaction
//!   chords).
//!
//! The incidence entry is `+1` where an edge leaves a vertex and `-1` where it enters.
//!
//! ## The unknowns of the cut-set equations ("slots")
//! The cut-set equations of the `2n` vertices other than `O0` are solved for `2n` unknowns: the
//! reaction chords and the base reactions on the branches of the joints on the base. They are
//! ordered joint by joint, slot `2i-2` (0-based; joint i 1-based) the parent's side of joint i
//! (its parent chord, or its base branch) and slot `2i-1` its body's chord. [`EnergyGraph::p_hat`]
//! is the reduced incidence restricted to those columns, in that order: upper triangular (a
//! joint's parent comes before it), with `-1` on the diagonal at contact rows and `+1` at
//! mass-centre rows, so always invertible. `P^-1(s, v)` is `-1` for the parent's side of joint i
//! and `+1` for its body's chord where vertex `v` lies in the subtree of joint i (its contact
//! point included for the parent's side only), `0` elsewhere: a reaction is the sum of what the
//! bodies beyond it carry. In a chain that is the upper triangle with `(-1)^r`.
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
//!
//! ## A tree against the paper's chain (docs/dynamics.md)
//! Only the parent's-side chords move: `C_{p(i)} -> C_{p(i),i}` leaves the parent's mass centre
//! instead of the previous body's. So `P` keeps its body-side columns (`-1` at `C_{p(i),i}`, `+1`
//! at `C_i`) and its parent-side columns put their `+1` at `C_{p(i)}`; `E` is unchanged; `P*`
//! (the mass-centre rows of `P`) maps the angular velocity of each chord's tail body, now the
//! parent's for a parent-side chord; each further joint on the base adds a branch to the unknowns
//! and removes a chord. Every equation of section 2.2 then holds as written with these matrices.

use nalgebra::DMatrix;
use std::fmt::Write as _;

/// What a vertex stands for (indices 1-based as in the paper).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Vertex {
    /// `O0`, the origin of the base frame (the graph's root).
    Root,
    /// `C_{parent,joint}`, the contact point of joint `joint` on body `parent` (0: the base).
    Contact {
        /// The joint (1-based).
        joint: usize,
        /// The body it is on (1-based; 0: the base).
        parent: usize,
    },
    /// `C_i`, the mass centre of link i.
    MassCentre(usize),
}

impl Vertex {
    /// Its name in the figures: `O0`, `C0,1`, `C1`.
    pub fn label(&self) -> String {
        match self {
            Vertex::Root => "O0".into(),
            Vertex::Contact { joint, parent } => format!("C{parent},{joint}"),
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
    /// The paper's number (external chords are printed as `[2i]`, see [`Edge::label`]).
    pub number: usize,
    /// Branch, reaction chord or external chord.
    pub kind: EdgeKind,
    /// The vertex it leaves.
    pub tail: usize,
    /// The vertex it enters.
    pub head: usize,
    /// The joint (1-based) the edge belongs to: a branch's vertex's joint, a reaction chord's
    /// contact point's joint, an external chord's body.
    pub joint: usize,
}

impl Edge {
    /// The label printed in Figure 8: the number, external chords as `[2i]`.
    pub fn label(&self) -> String {
        match self.kind {
            EdgeKind::ExternalChord => format!("[{}]", 2 * self.joint),
            _ => self.number.to_string(),
        }
    }
}

/// The energy graph of an n-joint chain or tree.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct EnergyGraph {
    /// Joints.
    pub n: usize,
    /// Parent joint of each joint (0-based; `None`: on the base), parents before children.
    pub parents: Vec<Option<usize>>,
    /// `O0`, then per joint its contact point and its link's mass centre.
    pub vertices: Vec<Vertex>,
    /// Branches `1..=2n`, then the reaction chords, then the `n` external chords.
    pub edges: Vec<Edge>,
    /// Per slot (see the module docs), the index into `edges` of its unknown.
    slots: Vec<usize>,
}

impl EnergyGraph {
    /// The graph of Figure 3: a chain of `n >= 1` joints.
    pub fn new(n: usize) -> Self {
        let parents: Vec<Option<usize>> = (0..n).map(|i| i.checked_sub(1)).collect();
        Self::tree(&parents)
    }

    /// The graph of a model (a chain or a tree).
    pub fn of(model: &crate::Model) -> Self {
        let parents: Vec<Option<usize>> = model.joints.iter().map(|j| j.parent).collect();
        Self::tree(&parents)
    }

    /// The graph of a tree: `parents[i]` is joint i's parent joint (0-based), `None` on the base.
    /// A [`crate::Model`] guarantees what this asserts: at least one joint, parents before
    /// children.
    pub fn tree(parents: &[Option<usize>]) -> Self {
        let n = parents.len();
        assert!(n >= 1, "an energy graph needs at least one joint");
        for (i, p) in parents.iter().enumerate() {
            assert!(p.is_none_or(|p| p < i), "joint {i}'s parent comes after it");
        }
        let contact = |i: usize| 2 * i + 1; // vertex of C_{p(i),i}, 0-based joint
        let centre = |i: usize| 2 * i + 2; // vertex of C_i
        let mut vertices = vec![Vertex::Root];
        for (i, p) in parents.iter().enumerate() {
            vertices.push(Vertex::Contact {
                joint: i + 1,
                parent: p.map_or(0, |p| p + 1),
            });
            vertices.push(Vertex::MassCentre(i + 1));
        }
        let roots = parents.iter().filter(|p| p.is_none()).count();
        let mut edges = Vec::with_capacity(5 * n - roots);
        for k in 1..=2 * n {
            edges.push(Edge {
                number: k,
                kind: EdgeKind::Branch,
                tail: 0,
                head: k,
                joint: k.div_ceil(2),
            });
        }
        let mut slots = Vec::with_capacity(2 * n);
        for (i, p) in parents.iter().enumerate() {
            let mut chord = |tail: usize| {
                edges.push(Edge {
                    number: edges.len() + 1,
                    kind: EdgeKind::ReactionChord,
                    tail,
                    head: contact(i),
                    joint: i + 1,
                });
                edges.len() - 1
            };
            let parent_side = match p {
                Some(p) => chord(centre(*p)),
                None => 2 * i, // the branch O0 -> C_{0,i}
            };
            let body_side = chord(centre(i));
            slots.extend([parent_side, body_side]);
        }
        for i in 0..n {
            edges.push(Edge {
                number: edges.len() + 1,
                kind: EdgeKind::ExternalChord,
                tail: 0,
                head: centre(i),
                joint: i + 1,
            });
        }
        EnergyGraph {
            n,
            parents: parents.to_vec(),
            vertices,
            edges,
            slots,
        }
    }

    /// Whether the graph is the paper's chain (one joint on the base, each on the one before).
    pub fn is_chain(&self) -> bool {
        self.parents
            .iter()
            .enumerate()
            .all(|(i, p)| *p == i.checked_sub(1))
    }

    /// Number of vertices `v = 2n + 1`.
    pub fn vertex_count(&self) -> usize {
        self.vertices.len()
    }

    /// Number of edges: `5n - 1` for a chain, `5n - r` with `r` joints on the base.
    pub fn edge_count(&self) -> usize {
        self.edges.len()
    }

    /// Number of reaction chords: `2n - 1` for a chain, `2n - r` with `r` joints on the base.
    pub fn reaction_chord_count(&self) -> usize {
        self.edges
            .iter()
            .filter(|e| e.kind == EdgeKind::ReactionChord)
            .count()
    }

    /// Number of chords (reaction and external).
    pub fn chord_count(&self) -> usize {
        self.edge_count() - 2 * self.n
    }

    /// For each slot (see the module docs), the index into [`Self::edges`] of its unknown.
    pub fn slots(&self) -> &[usize] {
        &self.slots
    }

    /// For each reaction chord (in edge order), its slot.
    pub fn chord_slots(&self) -> Vec<usize> {
        let first = 2 * self.n;
        let mut of = vec![0; self.reaction_chord_count()];
        for (s, &e) in self.slots.iter().enumerate() {
            if e >= first {
                of[e - first] = s;
            }
        }
        of
    }

    /// Index among the reaction chords of joint i's own body's chord `C_i -> C_{p(i),i}`
    /// (0-based joint).
    pub fn body_chord(&self, i: usize) -> usize {
        self.slots[2 * i + 1] - 2 * self.n
    }

    /// Index among the reaction chords of joint i's parent-side chord, `None` on the base.
    pub fn parent_chord(&self, i: usize) -> Option<usize> {
        self.parents[i].map(|_| self.slots[2 * i] - 2 * self.n)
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

    /// `P`: the reaction-chord columns of the reduced incidence, `2n x (2n-1)` for a chain.
    pub fn p(&self) -> DMatrix<f64> {
        self.block(EdgeKind::ReactionChord)
    }

    /// `E`: the external-chord columns of the reduced incidence, `2n x n`.
    pub fn e(&self) -> DMatrix<f64> {
        self.block(EdgeKind::ExternalChord)
    }

    /// `U_c`: unit matrix of the order of the number of chords (`3n - 1` for a chain).
    pub fn u_c(&self) -> DMatrix<f64> {
        DMatrix::identity(self.chord_count(), self.chord_count())
    }

    /// `V_c = -[P E]`, so that the cut-set equations read `[U_b V_c] [Y_b; Y_c] = 0` (2), (8).
    pub fn v_c(&self) -> DMatrix<f64> {
        -self
            .reduced_incidence()
            .columns(2 * self.n, self.chord_count())
    }

    /// `V_b = -V_c^T` (10): circuit equations `[V_b U_c] [X_b; X_c] = 0` (7), (9).
    pub fn v_b(&self) -> DMatrix<f64> {
        -self.v_c().transpose()
    }

    /// `P^`, `2n x 2n`, invertible: the reduced incidence's columns of the slots' unknowns (the
    /// base forces on the branches of the joints on the base, and the reaction chords). For a
    /// chain `P^ = [branch-1 column | P]`, and `-P^` is the matrix printed as (4).
    pub fn p_hat(&self) -> DMatrix<f64> {
        self.reduced_incidence().select_columns(self.slots.iter())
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
            let _ = write!(s, "{:>5}", e.label());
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
                e.label()
            );
        }
        s.push_str("}\n");
        s
    }
}
