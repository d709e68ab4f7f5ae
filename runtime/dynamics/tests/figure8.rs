//! The energy graph: Figure 8 of the paper (with its misprint corrected), the matrices
//! `U_b, P, E, U_c, P*` and the identities (10)-(16).

use nalgebra::DMatrix;
use tellegen_dynamics::EnergyGraph;
use tellegen_dynamics::graph::EdgeKind;
use tellegen_dynamics::sample::random_tree;

/// Figure 8 as printed: rows O0, C01, C1, C12, C2, C23, C3; columns 1..11, [2], [4], [6].
const FIGURE8_PRINTED: [[i8; 14]; 7] = [
    [1, 1, 1, 1, 1, 1, 0, 0, 0, 0, 0, 1, 1, 1],
    [-1, 0, 0, 0, 0, 0, -1, 0, 0, 0, 0, 0, 0, 0],
    [0, -1, 0, 0, 0, 0, 1, 1, 0, 0, 0, -1, 0, 0],
    [0, 0, -1, 0, 0, 0, 0, -1, -1, 0, 0, 0, 0, 0],
    [0, 0, 0, -1, 0, 0, 0, 0, 1, 1, 0, 0, -1, 0],
    [0, 0, 0, 0, -1, 0, 0, 0, -1, -1, 0, 0, 0, 0],
    [0, 0, 0, 0, 0, -1, 0, 0, 0, 0, 1, 0, 0, -1],
];

fn printed() -> DMatrix<f64> {
    DMatrix::from_fn(7, 14, |r, c| FIGURE8_PRINTED[r][c] as f64)
}

#[test]
fn figure8_is_reproduced_except_its_misprinted_row() {
    let g = EnergyGraph::new(3);
    assert_eq!(
        (g.vertex_count(), g.edge_count()),
        (7, 14),
        "v = 2n+1, sigma = 5n-1"
    );
    let ours = g.incidence();
    let fig = printed();
    let diff: Vec<(usize, usize)> = (0..7)
        .flat_map(|r| (0..14).map(move |c| (r, c)))
        .filter(|&(r, c)| ours[(r, c)] != fig[(r, c)])
        .collect();
    // The misprint: row C_{2,3} (index 5) marks edges 9 and 10; it must mark 10 and 11.
    assert_eq!(
        diff,
        vec![(5, 8), (5, 10)],
        "only the C23 entries of edges 9 and 11 differ"
    );
    assert_eq!(
        (ours[(5, 8)], ours[(5, 9)], ours[(5, 10)]),
        (0.0, -1.0, -1.0)
    );
    // As printed, column 9 has two -1 (C12 and C23) and column 11 no -1: not an incidence matrix.
    let col_sum = |m: &DMatrix<f64>, c: usize| m.column(c).sum();
    assert_eq!(col_sum(&fig, 8), -1.0);
    assert_eq!(col_sum(&fig, 10), 1.0);
    for c in 0..14 {
        assert_eq!(col_sum(&ours, c), 0.0, "each column: one +1, one -1");
    }
}

#[test]
fn incidence_table_prints_like_figure8() {
    let t = EnergyGraph::new(3).table();
    let lines: Vec<&str> = t.lines().collect();
    assert_eq!(
        lines[0].split_whitespace().collect::<Vec<_>>(),
        [
            "1", "2", "3", "4", "5", "6", "7", "8", "9", "10", "11", "[2]", "[4]", "[6]"
        ]
    );
    assert!(lines[6].trim_start().starts_with("C2,3"));
    assert_eq!(
        lines[6].split_whitespace().skip(1).collect::<Vec<_>>(),
        [
            "0", "0", "0", "0", "-1", "0", "0", "0", "0", "-1", "-1", "0", "0", "0"
        ]
    );
    let dot = EnergyGraph::new(3).to_dot();
    assert_eq!(dot.matches("->").count(), 14);
    assert!(dot.contains("v6 -> v5 [label=\"11\", color=red"));
}

/// The graphs the identities are checked on: chains of 1 to 8 joints, the Panda with its two
/// fingers on the hand (joint 7), a hand of fingers on the base, and random trees.
fn graphs() -> Vec<EnergyGraph> {
    let mut g: Vec<EnergyGraph> = (1..=8).map(EnergyGraph::new).collect();
    g.push(EnergyGraph::tree(&PANDA));
    g.push(EnergyGraph::tree(&[None, Some(0), None, Some(2), None]));
    for (n, seed) in [(4, 1), (9, 2), (13, 3), (24, 4)] {
        g.push(EnergyGraph::of(&random_tree(n, 0.3, seed)));
    }
    g
}

/// The Panda's parent array (example-robot-data's URDF in Pinocchio's order; 0-based).
const PANDA: [Option<usize>; 9] = [
    None,
    Some(0),
    Some(1),
    Some(2),
    Some(3),
    Some(4),
    Some(5),
    Some(6),
    Some(6),
];

#[test]
fn matrices_and_identities_10_to_16() {
    for g in graphs() {
        let n = g.n;
        let roots = g.parents.iter().filter(|p| p.is_none()).count();
        let chords = 3 * n - roots;
        let (ub, p, e, uc) = (g.u_b(), g.p(), g.e(), g.u_c());
        assert_eq!(ub, DMatrix::identity(2 * n, 2 * n));
        assert_eq!(
            (p.nrows(), p.ncols()),
            (2 * n, 2 * n - roots),
            "2n-1 reaction chords in a chain, one fewer per further joint on the base"
        );
        assert_eq!(g.edge_count(), 5 * n - roots);
        assert_eq!((e.nrows(), e.ncols()), (2 * n, n));
        for i in 0..n {
            assert_eq!(e[(2 * i + 1, i)], -1.0, "E: -1 at row C_i, column i");
        }
        let (vb, vc) = (g.v_b(), g.v_c());
        // (10)
        assert_eq!(vb, -vc.transpose());
        // (11) [U_b V_c] [V_b^T; U_c] = 0 and (12) [V_b U_c] [U_b; V_c^T] = 0
        let q = concat_h(&ub, &vc);
        let b = concat_h(&vb, &uc);
        assert_eq!(&q * b.transpose(), DMatrix::zeros(2 * n, chords));
        assert_eq!(&b * q.transpose(), DMatrix::zeros(chords, 2 * n));
        // (16) [U_b, -V_b^T] [-V_c; U_c] = 0
        let left = concat_h(&ub, &(-vb.transpose()));
        let right = concat_v(&(-&vc), &uc);
        assert_eq!(left * right, DMatrix::zeros(2 * n, chords));
        // The cut-set matrix is the (negated) reduced incidence, and the fundamental circuits
        // traced through the tree (chord + the two branches back to O0) give [V_b U_c]: A B^T = 0.
        assert_eq!(q, -g.reduced_incidence());
        let a = g.incidence();
        for c in 0..g.edge_count() {
            assert_eq!(a.column(c).sum(), 0.0, "each column: one +1, one -1");
            assert_eq!(a.column(c).abs().sum(), 2.0);
        }
        let circuits = traced_circuits(&g);
        assert_eq!(&a * circuits.transpose(), DMatrix::zeros(2 * n + 1, chords));
        assert_eq!(circuits, b);
    }
}

/// A tree's graph is the chain's where the tree is a chain, and where it branches only the
/// parent-side chords move: `C_{p(i)} -> C_{p(i),i}` leaves the parent's mass centre.
#[test]
fn a_trees_chords_hang_from_the_parent_body() {
    for n in 1..=8 {
        let parents: Vec<Option<usize>> = (0..n).map(|i: usize| i.checked_sub(1)).collect();
        assert_eq!(EnergyGraph::tree(&parents), EnergyGraph::new(n));
        assert!(EnergyGraph::new(n).is_chain());
    }
    let g = EnergyGraph::tree(&PANDA);
    assert!(!g.is_chain());
    // chords 19..=35 (2n+1 = 19), joint by joint: joint 9's parent side leaves C7 for C7,9
    let chord = |number: usize| g.edges.iter().find(|e| e.number == number).unwrap();
    let vertex = |label: &str| g.vertices.iter().position(|v| v.label() == label).unwrap();
    let (side, body) = (chord(34), chord(35));
    assert_eq!((side.tail, side.head), (vertex("C7"), vertex("C7,9")));
    assert_eq!((body.tail, body.head), (vertex("C9"), vertex("C7,9")));
    assert_eq!(g.parent_chord(8), Some(15));
    assert_eq!(g.body_chord(8), 16);
    // C7 carries its own chord and the parent sides of joints 8 and 9
    let p = g.p();
    let leaving: Vec<usize> = (0..p.ncols())
        .filter(|&c| p[(vertex("C7") - 1, c)] == 1.0)
        .collect();
    assert_eq!(leaving, [12, 13, 15]);
    let t = g.table();
    assert!(t.lines().any(|l| l.trim_start().starts_with("C7,9")));
    assert_eq!(
        t.lines().next().unwrap().split_whitespace().last(),
        Some("[18]")
    );
    // a second joint on the base: its branch carries a base reaction, and it has no parent side
    let hand = EnergyGraph::tree(&[None, Some(0), None]);
    assert_eq!(hand.parent_chord(2), None);
    assert_eq!(
        hand.slots()[4],
        4,
        "slot 2i of a joint on the base: branch 2i+1"
    );
    assert_eq!(hand.reaction_chord_count(), 4);
}

/// `P^` is upper triangular in slot order, and `P^-1` is the subtree rule of `graph.rs`: the
/// parent's side of joint i sums (with -1) its contact point and every vertex of its subtree, its
/// body's chord (with +1) the subtree without the contact point.
#[test]
fn p_hat_inverse_sums_the_subtrees() {
    for g in graphs() {
        let n = g.n;
        let p_hat = g.p_hat();
        assert_eq!(
            p_hat.lower_triangle(),
            DMatrix::from_diagonal(&p_hat.diagonal())
        );
        let inv = p_hat.try_inverse().unwrap();
        // the joint of each vertex's body (a contact point: the joint it carries)
        let in_subtree = |v: usize, i: usize| {
            let mut j = Some(v / 2);
            while let Some(k) = j {
                if k == i {
                    return true;
                }
                j = g.parents[k];
            }
            false
        };
        for i in 0..n {
            for v in 0..2 * n {
                let inside = in_subtree(v, i);
                let parent_side = if inside { -1.0 } else { 0.0 };
                let body = if inside && v != 2 * i { 1.0 } else { 0.0 };
                assert_eq!(
                    inv[(2 * i, v)],
                    parent_side,
                    "n = {n}: slot {}, vertex {v}",
                    2 * i
                );
                assert_eq!(
                    inv[(2 * i + 1, v)],
                    body,
                    "n = {n}: slot {}, vertex {v}",
                    2 * i + 1
                );
            }
        }
    }
}

/// Fundamental circuit of every chord, found by walking the tree: orientation of the chord, the
/// branch to its tail traversed forwards, the branch to its head backwards.
fn traced_circuits(g: &EnergyGraph) -> DMatrix<f64> {
    let chords: Vec<_> = g
        .edges
        .iter()
        .enumerate()
        .filter(|(_, e)| e.kind != EdgeKind::Branch)
        .collect();
    let mut b = DMatrix::zeros(chords.len(), g.edge_count());
    for (row, (col, e)) in chords.iter().enumerate() {
        b[(row, *col)] = 1.0;
        let branch_to = |v: usize| {
            g.edges
                .iter()
                .position(|x| x.kind == EdgeKind::Branch && x.head == v)
        };
        if let Some(t) = branch_to(e.tail) {
            b[(row, t)] += 1.0;
        }
        if let Some(h) = branch_to(e.head) {
            b[(row, h)] -= 1.0;
        }
    }
    b
}

#[test]
fn p_hat_is_the_papers_p_and_its_inverse_is_triangular_with_unit_entries() {
    for n in 1..=8 {
        let g = EnergyGraph::new(n);
        let p_hat = g.p_hat();
        let m = 2 * n;
        // (4): p_ii = p_{i,i+1} = (-1)^(i-1) (1-based), zero elsewhere; it is -P^.
        let eq4 = DMatrix::from_fn(m, m, |r, c| {
            let i = r + 1;
            if c == r || c == r + 1 {
                if (i - 1) % 2 == 0 { 1.0 } else { -1.0 }
            } else {
                0.0
            }
        });
        assert_eq!(-&p_hat, eq4, "n = {n}");
        let inv = p_hat.clone().try_inverse().unwrap();
        for r in 0..m {
            for c in 0..m {
                let want = if c >= r {
                    if (r + 1) % 2 == 0 { 1.0 } else { -1.0 }
                } else {
                    0.0
                };
                assert!((inv[(r, c)] - want).abs() < 1e-14, "P^-1({r},{c})");
            }
        }
        // the chord block alone is not square: the base force is the missing unknown
        assert_eq!(g.p().ncols() + 1, m);
    }
}

#[test]
fn p_star_keeps_the_mass_centre_rows() {
    let g = EnergyGraph::new(3);
    let ps = g.p_star();
    let p = g.p();
    for r in 0..6 {
        let keep = r % 2 == 1; // rows C1, C2, C3
        for c in 0..5 {
            assert_eq!(ps[(r, c)], if keep { p[(r, c)] } else { 0.0 });
        }
    }
    // (21) as printed keeps rows i odd (1-based) of -P^ = rows C01, C12, C23 in Figure 8's order:
    // read with Figure 8's numbering it would put the connection moments on the massless contact
    // points. It is consistent only with the odd-mass-centre numbering of (17), (18) and (34).
    let printed_21 = DMatrix::from_fn(6, 6, |r, c| {
        if r % 2 == 0 && (c == r || c == r + 1) {
            -1.0
        } else {
            0.0
        }
    });
    let p_hat = g.p_hat();
    for r in 0..6 {
        let is_contact_row = r % 2 == 0;
        assert_eq!(printed_21.row(r).iter().any(|&x| x != 0.0), is_contact_row);
        if is_contact_row {
            assert_eq!(printed_21.row(r), p_hat.row(r), "(21) = rows of P^ = -P(4)");
        }
    }
}

fn concat_h(a: &DMatrix<f64>, b: &DMatrix<f64>) -> DMatrix<f64> {
    let mut m = DMatrix::zeros(a.nrows(), a.ncols() + b.ncols());
    m.columns_mut(0, a.ncols()).copy_from(a);
    m.columns_mut(a.ncols(), b.ncols()).copy_from(b);
    m
}

fn concat_v(a: &DMatrix<f64>, b: &DMatrix<f64>) -> DMatrix<f64> {
    let mut m = DMatrix::zeros(a.nrows() + b.nrows(), a.ncols());
    m.rows_mut(0, a.nrows()).copy_from(a);
    m.rows_mut(a.nrows(), b.nrows()).copy_from(b);
    m
}
