//! The canonical expanded form: a polynomial in the atoms with like terms collected and every
//! `sq_i^2` replaced by `1 - cq_i^2` (so each power of a sine is 0 or 1, and two expressions
//! are equal as functions exactly when their canonical forms are). Products of sines and
//! cosines of single joint angles express every product of sums (`cos(q2 + q3) = cq2 cq3 -
//! sq2 sq3`), so no sum atoms are needed.
//!
//! With numeric parameters the coefficients are floating-point products; terms that cancel in
//! exact arithmetic leave rounding residue, which is dropped below `RESIDUE` times the largest
//! coefficient of the sum they appear in. This is a display form: the generated code is made
//! from the expression graph, not from this.

use std::collections::{BTreeMap, HashMap};

use crate::expr::{Arena, AtomId, Node};
use crate::symbols::Symbols;

/// Relative size below which a collected coefficient counts as cancelled.
pub const RESIDUE: f64 = 1e-12;

/// Atoms with positive exponents, sorted by atom; empty for the constant term.
#[derive(Debug, Clone, PartialEq, Eq, Hash, PartialOrd, Ord, Default)]
pub struct Monomial(pub Vec<(AtomId, u32)>);

impl Monomial {
    /// The sum of its exponents.
    pub fn degree(&self) -> u32 {
        self.0.iter().map(|(_, e)| e).sum()
    }

    fn times(&self, o: &Monomial) -> Monomial {
        let mut m: BTreeMap<AtomId, u32> = self.0.iter().copied().collect();
        for &(a, e) in &o.0 {
            *m.entry(a).or_default() += e;
        }
        Monomial(m.into_iter().collect())
    }

    /// Splits into the atoms `keep` accepts and the rest.
    pub fn split(&self, keep: impl Fn(AtomId) -> bool) -> (Monomial, Monomial) {
        let (a, b) = self.0.iter().partition(|(x, _)| keep(*x));
        (Monomial(a), Monomial(b))
    }
}

/// A polynomial: monomial -> coefficient, no zero coefficients.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Poly(pub BTreeMap<Monomial, f64>);

impl Poly {
    /// Its terms.
    pub fn len(&self) -> usize {
        self.0.len()
    }

    /// Whether it is zero (no terms).
    pub fn is_empty(&self) -> bool {
        self.0.is_empty()
    }

    fn constant(x: f64) -> Poly {
        let mut p = Poly::default();
        if x != 0.0 {
            p.0.insert(Monomial::default(), x);
        }
        p
    }

    fn add_term(&mut self, m: Monomial, c: f64) {
        let e = self.0.entry(m.clone()).or_insert(0.0);
        *e += c;
        if *e == 0.0 {
            self.0.remove(&m);
        }
    }

    fn prune(mut self, scale: f64) -> Poly {
        self.0.retain(|_, c| c.abs() > RESIDUE * scale);
        self
    }

    fn max_abs(&self) -> f64 {
        self.0.values().fold(0.0, |a, c| a.max(c.abs()))
    }

    /// Value at the given atom values.
    pub fn eval(&self, value: impl Fn(AtomId) -> f64) -> f64 {
        self.0
            .iter()
            .map(|(m, c)| {
                m.0.iter()
                    .fold(*c, |acc, &(a, e)| acc * value(a).powi(e as i32))
            })
            .sum()
    }
}

/// Expands expression-graph nodes into canonical polynomials, remembering every node it has
/// expanded (shared subexpressions are expanded once).
#[derive(Debug)]
pub struct Expander<'a> {
    arena: &'a Arena,
    /// sine atom -> cosine atom of the same joint
    cos_of: HashMap<AtomId, AtomId>,
    memo: HashMap<u32, Poly>,
    limit: usize,
}

impl<'a> Expander<'a> {
    /// `limit`: the most terms any intermediate polynomial may have.
    pub fn new(arena: &'a Arena, symbols: &Symbols, limit: usize) -> Self {
        let cos_of = symbols
            .iter()
            .filter_map(|(a, _)| symbols.cos_of_sin(a).map(|c| (a, c)))
            .collect();
        Expander {
            arena,
            cos_of,
            memo: HashMap::new(),
            limit,
        }
    }

    /// `m` with every `s^2` replaced by `1 - c^2`, as a polynomial.
    fn reduce(&self, m: Monomial, coef: f64, out: &mut Poly) {
        let square =
            m.0.iter()
                .position(|(a, e)| *e >= 2 && self.cos_of.contains_key(a));
        match square {
            None => out.add_term(m, coef),
            Some(k) => {
                let (s, e) = m.0[k];
                let c = self.cos_of[&s];
                let mut lower = m.clone();
                if e == 2 {
                    lower.0.remove(k);
                } else {
                    lower.0[k].1 -= 2;
                }
                let c2 = Monomial(vec![(c, 2)]);
                self.reduce(lower.times(&c2), -coef, out);
                self.reduce(lower, coef, out);
            }
        }
    }

    /// The canonical form of node `id`, or `None` when a polynomial on the way has more
    /// than `limit` terms.
    pub fn expand(&mut self, id: u32) -> Option<Poly> {
        // children first, iteratively (deep graphs would overflow a recursive walk)
        let order = crate::codegen::reachable(self.arena, &[id]);
        for k in order {
            if self.memo.contains_key(&k) {
                continue;
            }
            let p = match self.arena.nodes()[k as usize] {
                Node::Const(b) => Poly::constant(f64::from_bits(b)),
                Node::Atom(a) => {
                    let mut p = Poly::default();
                    p.0.insert(Monomial(vec![(a, 1)]), 1.0);
                    p
                }
                Node::Neg(a) => {
                    let mut p = self.memo[&a].clone();
                    p.0.values_mut().for_each(|c| *c = -*c);
                    p
                }
                Node::Add(a, b) => {
                    let (pa, pb) = (&self.memo[&a], &self.memo[&b]);
                    let scale = pa.max_abs().max(pb.max_abs());
                    let mut p = pa.clone();
                    for (m, c) in &pb.0 {
                        p.add_term(m.clone(), *c);
                    }
                    p.prune(scale)
                }
                Node::Mul(a, b) => {
                    let (pa, pb) = (&self.memo[&a], &self.memo[&b]);
                    if pa.len().saturating_mul(pb.len()) > self.limit.saturating_mul(4) {
                        return None;
                    }
                    let mut p = Poly::default();
                    for (ma, ca) in &pa.0 {
                        for (mb, cb) in &pb.0 {
                            self.reduce(ma.times(mb), ca * cb, &mut p);
                        }
                    }
                    let scale = pa.max_abs() * pb.max_abs();
                    p.prune(scale)
                }
            };
            if p.len() > self.limit {
                return None;
            }
            self.memo.insert(k, p);
        }
        self.memo.get(&id).cloned()
    }
}
