//! Expressions as a hash-consed DAG: every distinct subexpression exists once, so common
//! subexpressions are shared by construction, and each node is simplified as it is made
//! (constants folded, `0` and `1` dropped, negations pulled outward, commutative operands
//! ordered). [`Expr`] is a `Copy` handle into the arena of the current thread, which is what
//! lets the reference path's generic code (`nalgebra` matrices of `Expr`) run on symbols: see
//! [`derive`](fn@crate::derive) for the one place that opens an arena.

use std::cell::RefCell;
use std::collections::HashMap;
use std::fmt;
use std::ops::{Add, AddAssign, Mul, MulAssign, Neg, Sub, SubAssign};

use tellegen_dynamics::paper::GraphScalar;

/// Index of an atom (a symbol) in the [`crate::Symbols`] table.
pub type AtomId = u32;

/// A node of the DAG. Children always have smaller ids than their parents.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Node {
    /// A number, by its bits (`-0.0` is stored as `0.0`).
    Const(u64),
    /// A symbol of the [`crate::Symbols`] table.
    Atom(AtomId),
    /// The sum of two nodes.
    Add(u32, u32),
    /// The product of two nodes.
    Mul(u32, u32),
    /// The negation of a node.
    Neg(u32),
}

impl Node {
    /// The number a constant node stands for.
    pub fn constant(&self) -> Option<f64> {
        match self {
            Node::Const(b) => Some(f64::from_bits(*b)),
            _ => None,
        }
    }
}

/// The nodes of one derivation.
#[derive(Debug, Default, Clone)]
pub struct Arena {
    nodes: Vec<Node>,
    index: HashMap<Node, u32>,
    /// Arithmetic operations requested, before any simplification.
    requested: u64,
}

const ZERO: u32 = 0;
const ONE: u32 = 1;

impl Arena {
    fn new() -> Self {
        let mut a = Arena::default();
        a.intern(Node::Const(0.0f64.to_bits()));
        a.intern(Node::Const(1.0f64.to_bits()));
        a
    }

    /// Every node, by id (children before parents).
    pub fn nodes(&self) -> &[Node] {
        &self.nodes
    }

    /// Operations the procedure asked for (each `+`, `-`, `*`, negation), before folding and
    /// sharing: the size of the derivation "as written".
    pub fn requested(&self) -> u64 {
        self.requested
    }

    fn intern(&mut self, node: Node) -> u32 {
        if let Some(&id) = self.index.get(&node) {
            return id;
        }
        let id = self.nodes.len() as u32;
        self.nodes.push(node);
        self.index.insert(node, id);
        id
    }

    fn constant_of(&self, id: u32) -> Option<f64> {
        self.nodes[id as usize].constant()
    }

    pub(crate) fn number(&mut self, x: f64) -> u32 {
        let x = if x == 0.0 { 0.0 } else { x };
        self.intern(Node::Const(x.to_bits()))
    }

    pub(crate) fn atom(&mut self, a: AtomId) -> u32 {
        self.intern(Node::Atom(a))
    }

    fn neg(&mut self, a: u32) -> u32 {
        match self.nodes[a as usize] {
            Node::Const(b) => self.number(-f64::from_bits(b)),
            Node::Neg(x) => x,
            _ => self.intern(Node::Neg(a)),
        }
    }

    fn add(&mut self, a: u32, b: u32) -> u32 {
        match (self.constant_of(a), self.constant_of(b)) {
            (Some(x), Some(y)) => return self.number(x + y),
            (Some(0.0), _) => return b,
            (_, Some(0.0)) => return a,
            _ => {}
        }
        match (self.nodes[a as usize], self.nodes[b as usize]) {
            (Node::Neg(x), _) if x == b => return ZERO,
            (_, Node::Neg(y)) if y == a => return ZERO,
            // -x + -y = -(x + y)
            (Node::Neg(x), Node::Neg(y)) => {
                let s = self.add(x, y);
                return self.neg(s);
            }
            _ => {}
        }
        // like terms: c x + d x = (c + d) x
        let (ca, xa) = self.scaled(a);
        let (cb, xb) = self.scaled(b);
        if xa == xb {
            let c = self.number(ca + cb);
            return self.mul(c, xa);
        }
        // and with the constant inside a product: (c x) y + (d y) x = (c + d) (x y)
        if let (Some((ca, xa, ya)), Some((cb, xb, yb))) = (self.product(a), self.product(b))
            && (xa, ya) == (xb, yb)
        {
            let p = self.mul(xa, ya);
            let c = self.number(ca + cb);
            return self.mul(c, p);
        }
        let (a, b) = if a <= b { (a, b) } else { (b, a) };
        self.intern(Node::Add(a, b))
    }

    /// `id` as `c x y` (factors ordered) where a constant sits anywhere in a product of two.
    fn product(&self, id: u32) -> Option<(f64, u32, u32)> {
        let (c, x) = self.scaled(id);
        let Node::Mul(l, r) = self.nodes[x as usize] else {
            return None;
        };
        let (cl, l) = self.scaled(l);
        let (cr, r) = self.scaled(r);
        let (l, r) = if l <= r { (l, r) } else { (r, l) };
        Some((c * cl * cr, l, r))
    }

    /// `id` as `c x` with a constant `c`: `x` itself is `1 x`, `-x` is `-1 x`.
    fn scaled(&self, id: u32) -> (f64, u32) {
        let (sign, x) = match self.nodes[id as usize] {
            Node::Neg(x) => (-1.0, x),
            _ => (1.0, id),
        };
        if let Node::Mul(l, r) = self.nodes[x as usize] {
            if let Some(c) = self.constant_of(l) {
                return (sign * c, r);
            }
            if let Some(c) = self.constant_of(r) {
                return (sign * c, l);
            }
        }
        (sign, x)
    }

    fn mul(&mut self, a: u32, b: u32) -> u32 {
        match (self.constant_of(a), self.constant_of(b)) {
            (Some(x), Some(y)) => return self.number(x * y),
            (Some(0.0), _) => return ZERO,
            (_, Some(0.0)) => return ZERO,
            (Some(1.0), _) => return b,
            (_, Some(1.0)) => return a,
            (Some(-1.0), _) => return self.neg(b),
            (_, Some(-1.0)) => return self.neg(a),
            _ => {}
        }
        // negations outward: (-x) y = -(x y)
        if let Node::Neg(x) = self.nodes[a as usize] {
            let p = self.mul(x, b);
            return self.neg(p);
        }
        if let Node::Neg(y) = self.nodes[b as usize] {
            let p = self.mul(a, y);
            return self.neg(p);
        }
        // negative constants as negations, so that c x and -c x share c x
        if let Some(x) = self.constant_of(a).filter(|x| *x < 0.0) {
            let c = self.number(-x);
            let p = self.mul(c, b);
            return self.neg(p);
        }
        if self.constant_of(b).is_some_and(|y| y < 0.0) {
            return self.mul(b, a);
        }
        // constants gather: c (d x) = (c d) x
        let (a, b) = if self.constant_of(b).is_some() {
            (b, a)
        } else {
            (a, b)
        };
        if let (Some(c), Node::Mul(l, r)) = (self.constant_of(a), self.nodes[b as usize]) {
            let inner = match (self.constant_of(l), self.constant_of(r)) {
                (Some(d), _) => Some((d, r)),
                (_, Some(d)) => Some((d, l)),
                _ => None,
            };
            if let Some((d, x)) = inner {
                let cd = self.number(c * d);
                return self.mul(cd, x);
            }
        }
        let (a, b) = if a <= b { (a, b) } else { (b, a) };
        self.intern(Node::Mul(a, b))
    }
}

thread_local! {
    static ARENA: RefCell<Option<Arena>> = const { RefCell::new(None) };
}

/// Runs `f` with a fresh arena on this thread and returns its result with the arena.
/// `Expr` handles are only meaningful inside `f` and, afterwards, as ids into the returned
/// arena.
pub fn with_arena<R>(f: impl FnOnce() -> R) -> (R, Arena) {
    ARENA.with(|a| *a.borrow_mut() = Some(Arena::new()));
    let r = f();
    let arena = ARENA.with(|a| a.borrow_mut().take()).expect("arena open");
    (r, arena)
}

/// `f` on the open arena; `operation` counts it as an arithmetic operation requested.
fn arena<R>(operation: bool, f: impl FnOnce(&mut Arena) -> R) -> R {
    ARENA.with(|a| {
        let mut a = a.borrow_mut();
        let a = a
            .as_mut()
            .expect("Expr arithmetic outside tellegen_closed_form::expr::with_arena");
        a.requested += u64::from(operation);
        f(a)
    })
}

/// A handle to a node of the current thread's arena.
#[derive(Clone, Copy, PartialEq, Eq, Hash)]
pub struct Expr(pub(crate) u32);

impl Expr {
    /// Its node's id in the arena.
    pub fn id(self) -> u32 {
        self.0
    }

    /// The expression of atom `a`.
    pub fn atom(a: AtomId) -> Expr {
        Expr(arena(false, |x| x.atom(a)))
    }
}

impl fmt::Debug for Expr {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "e{}", self.0)
    }
}

impl Add for Expr {
    type Output = Expr;
    fn add(self, o: Expr) -> Expr {
        Expr(arena(true, |a| a.add(self.0, o.0)))
    }
}

impl Sub for Expr {
    type Output = Expr;
    fn sub(self, o: Expr) -> Expr {
        Expr(arena(true, |a| {
            let n = a.neg(o.0);
            a.add(self.0, n)
        }))
    }
}

impl Mul for Expr {
    type Output = Expr;
    fn mul(self, o: Expr) -> Expr {
        Expr(arena(true, |a| a.mul(self.0, o.0)))
    }
}

impl Neg for Expr {
    type Output = Expr;
    fn neg(self) -> Expr {
        Expr(arena(true, |a| a.neg(self.0)))
    }
}

impl AddAssign for Expr {
    fn add_assign(&mut self, o: Expr) {
        *self = *self + o;
    }
}

impl SubAssign for Expr {
    fn sub_assign(&mut self, o: Expr) {
        *self = *self - o;
    }
}

impl MulAssign for Expr {
    fn mul_assign(&mut self, o: Expr) {
        *self = *self * o;
    }
}

impl num_traits::Zero for Expr {
    fn zero() -> Expr {
        Expr(ZERO)
    }
    fn is_zero(&self) -> bool {
        self.0 == ZERO
    }
}

impl num_traits::One for Expr {
    fn one() -> Expr {
        Expr(ONE)
    }
}

impl GraphScalar for Expr {
    fn constant(x: f64) -> Expr {
        Expr(arena(false, |a| a.number(x)))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn simplification_at_construction() {
        let ((), arena) = with_arena(|| {
            let x = Expr::atom(0);
            let y = Expr::atom(1);
            let zero = <Expr as num_traits::Zero>::zero();
            let one = <Expr as num_traits::One>::one();
            assert_eq!(x + zero, x);
            assert_eq!(x * one, x);
            assert_eq!(x * zero, zero);
            assert_eq!(x - x, zero);
            assert_eq!(-(-x), x);
            assert_eq!(x * y, y * x, "commutative operands are ordered");
            assert_eq!((-x) * y, -(x * y));
            let two = Expr::constant(2.0);
            let three = Expr::constant(3.0);
            assert_eq!(two * (three * x), Expr::constant(6.0) * x);
            assert_eq!(Expr::constant(-2.0) * x, -(two * x));
            assert_eq!((-x) + (-y), -(x + y));
            assert_eq!(two + three, Expr::constant(5.0));
            assert_eq!(two * x - x, x, "like terms collect");
            assert_eq!(x + x, two * x);
            assert_eq!(three * y - two * y, y);
        });
        // x, y, 2, 3, 6, -2, 5 and the few composite nodes: sharing keeps it small
        assert!(arena.nodes().len() < 30, "{}", arena.nodes().len());
    }
}
