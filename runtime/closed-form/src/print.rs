//! Text and LaTeX in the paper's notation: `a_ij` (upper triangle: `A` is symmetric), `b_i`,
//! and optionally the reactions, each as a sum over monomials of the joint state (`cq_i`,
//! `sq_i`, `q'_i`, ...) whose coefficients are numbers or, with symbolic parameters,
//! polynomials in them. Where a coefficient holds the same term for every mass from `m_i` to
//! `m_n`, it is written with the paper's `M_i = sum_{j>=i} m_j`.

use std::collections::BTreeMap;
use std::fmt::Write;

use crate::derive::ClosedForm;
use crate::error::{Error, Result};
use crate::expr::AtomId;
use crate::poly::{Expander, Monomial, Poly};
use crate::symbols::Symbol;

/// Output notation.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Notation {
    /// Plain text (`cq_1`, `m_2`).
    Text,
    /// LaTeX (`cq_{1}`, `\dot{q}_{1}`).
    Latex,
}

/// Most terms an element (or a step on the way to it) may have in the printed form.
pub const TERM_LIMIT: usize = 5_000;

/// A number with up to 6 significant digits.
pub fn number(x: f64) -> String {
    if x == x.round() && x.abs() < 1e6 {
        return format!("{}", x as i64);
    }
    let a = x.abs();
    if !(1e-4..1e6).contains(&a) {
        return format!("{x:.5e}");
    }
    let digits = (5 - a.log10().floor() as i32).max(0) as usize;
    let s = format!("{x:.digits$}");
    let s = s.trim_end_matches('0').trim_end_matches('.');
    s.to_string()
}

/// One factor of a term (an atom with its power, or `M_i`).
fn factor(name: &str, e: u32, notation: Notation) -> String {
    match (e, notation) {
        (1, _) => name.to_string(),
        (_, Notation::Text) => format!("{name}^{e}"),
        (_, Notation::Latex) => format!("{name}^{{{e}}}"),
    }
}

fn join(factors: &[String], notation: Notation) -> String {
    match notation {
        Notation::Text => factors.join(" "),
        Notation::Latex => factors.join("\\,"),
    }
}

struct Printer<'a> {
    cf: &'a ClosedForm,
    notation: Notation,
}

impl Printer<'_> {
    fn atom(&self, a: AtomId) -> String {
        match self.notation {
            Notation::Text => self.cf.symbols.text(a),
            Notation::Latex => self.cf.symbols.latex(a),
        }
    }

    fn monomial(&self, m: &Monomial) -> Vec<String> {
        m.0.iter()
            .map(|&(a, e)| factor(&self.atom(a), e, self.notation))
            .collect()
    }

    fn big_m(&self, i: usize) -> String {
        match self.notation {
            Notation::Text => format!("M{}", i + 1),
            Notation::Latex => format!("M_{{{}}}", i + 1),
        }
    }

    /// Signed terms `(coefficient, factors)` of a parameter polynomial, masses gathered into
    /// `M_i` where a term holds for every mass from `m_i` to `m_n`.
    fn parameter_terms(&self, p: &Poly) -> Vec<(f64, Vec<String>)> {
        let n = self.cf.dof();
        let symbols = &self.cf.symbols;
        // (rest, coefficient bits) -> masses it multiplies
        let mut by_rest: BTreeMap<(Monomial, u64), Vec<usize>> = BTreeMap::new();
        let mut out = Vec::new();
        for (m, &c) in &p.0 {
            let (mass, rest) = m.split(|a| symbols.is_mass(a).is_some());
            match mass.0.as_slice() {
                [(a, 1)] => by_rest
                    .entry((rest, c.to_bits()))
                    .or_default()
                    .push(symbols.is_mass(*a).expect("a mass")),
                _ => out.push((c, self.monomial(m))),
            }
        }
        for ((rest, bits), mut masses) in by_rest {
            let c = f64::from_bits(bits);
            masses.sort_unstable();
            let first = masses[0];
            let suffix = masses.len() >= 2 && masses == (first..n).collect::<Vec<_>>();
            let mass_atom = |j: usize| {
                symbols
                    .iter()
                    .find(|(a, _)| symbols.is_mass(*a) == Some(j))
                    .map(|(a, _)| a)
                    .expect("mass atom")
            };
            let groups: Vec<String> = if suffix {
                vec![self.big_m(first)]
            } else {
                masses.iter().map(|&j| self.atom(mass_atom(j))).collect()
            };
            for g in groups {
                let mut f = self.monomial(&rest);
                f.insert(0, g);
                out.push((c, f));
            }
        }
        out
    }

    fn sum(&self, terms: &[(f64, Vec<String>)]) -> String {
        let mut s = String::new();
        for (k, (c, f)) in terms.iter().enumerate() {
            let sign = if *c < 0.0 { "-" } else { "+" };
            let a = c.abs();
            let body = if f.is_empty() {
                number(a)
            } else if a == 1.0 {
                join(f, self.notation)
            } else {
                let mut all = vec![number(a)];
                all.extend(f.iter().cloned());
                join(&all, self.notation)
            };
            match (k, sign) {
                (0, "+") => s.push_str(&body),
                (0, _) => {
                    s.push('-');
                    s.push_str(&body);
                }
                _ => {
                    let _ = write!(s, " {sign} {body}");
                }
            }
        }
        if s.is_empty() { "0".into() } else { s }
    }

    /// The state monomials as printed factors, with the paper's angle sums: `k r cq_i cq_j - k r
    /// sq_i sq_j` is written `k r c_ij` and `k r (sq_i cq_j + cq_i sq_j)` is `k r s_ij`, where
    /// both terms are present with those coefficients (pairs of joints, taken greedily).
    fn angle_sums(&self, states: Vec<(Monomial, Poly)>) -> Vec<(Vec<String>, Poly)> {
        let symbols = &self.cf.symbols;
        let mut cos = BTreeMap::new();
        let mut sin = BTreeMap::new();
        for (a, s) in symbols.iter() {
            match s {
                Symbol::Cos { joint } => {
                    cos.insert(*joint, a);
                }
                Symbol::Sin { joint } => {
                    sin.insert(*joint, a);
                }
                _ => {}
            }
        }
        let index: BTreeMap<Monomial, usize> = states
            .iter()
            .enumerate()
            .map(|(k, (m, _))| (m.clone(), k))
            .collect();
        let negated = |p: &Poly| Poly(p.0.iter().map(|(m, c)| (m.clone(), -c)).collect());
        let mut used = vec![false; states.len()];
        let mut out = Vec::new();
        let sum = |kind: &str, i: usize, j: usize| match self.notation {
            Notation::Text => format!("{kind}{}{}", i + 1, j + 1),
            Notation::Latex => format!("{kind}_{{{}{}}}", i + 1, j + 1),
        };
        for (k, (m, coef)) in states.iter().enumerate() {
            if used[k] {
                continue;
            }
            let mut found = None;
            'pairs: for (&i, &ci) in &cos {
                for (&j, &cj) in cos.range(i + 1..) {
                    let (si, sj) = (sin[&i], sin[&j]);
                    let exp = |a| m.0.iter().find(|(x, _)| *x == a).map_or(0, |(_, e)| *e);
                    let rest = |drop: [AtomId; 2]| {
                        Monomial(
                            m.0.iter()
                                .filter(|(x, _)| !drop.contains(x))
                                .copied()
                                .collect(),
                        )
                    };
                    let with = |r: &Monomial, add: [AtomId; 2]| {
                        let mut v = r.0.clone();
                        v.extend(add.map(|a| (a, 1)));
                        v.sort_unstable();
                        Monomial(v)
                    };
                    // (this term, its partner, partner's coefficient, the sum's name)
                    let candidates = [
                        ([ci, cj], [si, sj], negated(coef), "c"),
                        ([si, cj], [ci, sj], coef.clone(), "s"),
                        ([ci, sj], [si, cj], coef.clone(), "s"),
                    ];
                    for (this, other, want, kind) in candidates {
                        if this.iter().any(|&a| exp(a) != 1) || other.iter().any(|&a| exp(a) != 0) {
                            continue;
                        }
                        let r = rest(this);
                        if let Some(&p) = index.get(&with(&r, other))
                            && !used[p]
                            && p != k
                            && states[p].1 == want
                        {
                            found = Some((p, r, sum(kind, i, j)));
                            break 'pairs;
                        }
                    }
                }
            }
            used[k] = true;
            match found {
                Some((p, r, name)) => {
                    used[p] = true;
                    let mut f = self.monomial(&r);
                    f.push(name);
                    out.push((f, coef.clone()));
                }
                None => out.push((self.monomial(m), coef.clone())),
            }
        }
        out
    }

    /// An element: state monomials with their (parameter) coefficients.
    fn element(&self, p: &Poly) -> String {
        let symbols = &self.cf.symbols;
        let mut by_state: BTreeMap<Monomial, Poly> = BTreeMap::new();
        for (m, &c) in &p.0 {
            let (params, state) = m.split(|a| symbols.is_parameter(a));
            by_state.entry(state).or_default().0.insert(params, c);
        }
        // lowest degree first
        let mut states: Vec<(Monomial, Poly)> = by_state.into_iter().collect();
        states.sort_by(|a, b| (a.0.degree(), &a.0).cmp(&(b.0.degree(), &b.0)));
        let mut terms: Vec<(f64, Vec<String>)> = Vec::new();
        for (sf, coef) in self.angle_sums(states) {
            let inner = self.parameter_terms(&coef);
            if inner.len() == 1 {
                let (c, mut f) = inner.into_iter().next().expect("one term");
                f.extend(sf);
                terms.push((c, f));
            } else {
                let (open, close) = match self.notation {
                    Notation::Text => ("(", ")"),
                    Notation::Latex => ("\\left(", "\\right)"),
                };
                let mut f = vec![format!("{open}{}{close}", self.sum(&inner))];
                f.extend(sf);
                terms.push((1.0, f));
            }
        }
        self.sum(&terms)
    }
}

fn expand(ex: &mut Expander, id: u32, element: &str) -> Result<Poly> {
    ex.expand(id).ok_or_else(|| Error::ExpansionTooLarge {
        element: element.to_string(),
        limit: TERM_LIMIT,
    })
}

/// `A` (upper triangle), `B` and, if asked, the reactions, one element per line.
pub fn print(cf: &ClosedForm, notation: Notation, reactions: bool) -> Result<String> {
    let n = cf.dof();
    let printer = Printer { cf, notation };
    let mut ex = Expander::new(&cf.arena, &cf.symbols, TERM_LIMIT);
    let mut lines: Vec<(String, String)> = Vec::new();
    let name = |base: &str, idx: String| match notation {
        Notation::Text => format!("{base}{idx}"),
        Notation::Latex => format!("{base}_{{{idx}}}"),
    };
    for i in 0..n {
        for j in i..n {
            let label = name("a", format!("{}{}", i + 1, j + 1));
            let p = expand(&mut ex, cf.mass_matrix[i * n + j], &label)?;
            lines.push((label, printer.element(&p)));
        }
    }
    for i in 0..n {
        let label = name("b", format!("{}", i + 1));
        let p = expand(&mut ex, cf.rhs[i], &label)?;
        lines.push((label, printer.element(&p)));
    }
    if reactions {
        const PARTS: [&str; 6] = ["fx", "fy", "fz", "nx", "ny", "nz"];
        for (i, r) in cf.reactions.iter().enumerate() {
            for (part, &id) in PARTS.iter().zip(r) {
                let label = match notation {
                    Notation::Text => format!("{part}{}", i + 1),
                    Notation::Latex => format!("{}_{{{},{}}}", &part[..1], i + 1, &part[1..]),
                };
                let p = expand(&mut ex, id, &label)?;
                lines.push((label, printer.element(&p)));
            }
        }
    }
    let mut out = String::new();
    match notation {
        Notation::Text => {
            for (l, e) in lines {
                let _ = writeln!(out, "{l} = {e}");
            }
        }
        Notation::Latex => {
            let _ = writeln!(out, "\\begin{{aligned}}");
            for (l, e) in lines {
                let _ = writeln!(out, "{l} &= {e} \\\\");
            }
            let _ = writeln!(out, "\\end{{aligned}}");
        }
    }
    Ok(out)
}
