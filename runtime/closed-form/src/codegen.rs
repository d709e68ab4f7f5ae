//! Generated code: Rust and C functions evaluating the closed form.
//!
//! Each function takes the nodes its outputs reach, in dependency order. A node used more than
//! once (a common subexpression) or returned becomes one assignment; a node used once is
//! written inline where it is used. Negations are never evaluated on their own: `a + (-b)` is
//! written `a - b` (the graph pulls every negation outward, so a negation only ever sits under
//! a sum or at an output). Variables: the atoms by their text names in lower case (`cq1`,
//! `dq1`, `t1` for `T1`, `ixx1`), shared subexpressions `v<node>`.

use std::fmt::Write;

use crate::derive::ClosedForm;
use crate::expr::{Arena, Node};
use crate::symbols::Symbol;

/// Target language.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Language {
    /// Rust functions over fixed-size arrays.
    Rust,
    /// C functions over `double` arrays.
    C,
}

/// A C identifier prefix from a model name (`paper-arm` -> `paper_arm_`): the generated C
/// functions' default prefix.
pub fn c_prefix(name: &str) -> String {
    let mut s: String = name
        .chars()
        .map(|c| if c.is_ascii_alphanumeric() { c } else { '_' })
        .collect();
    if s.is_empty() || s.starts_with(|c: char| c.is_ascii_digit()) {
        s.insert_str(0, "model_");
    }
    s.push('_');
    s
}

/// Arithmetic operations of an expression (or of several, shared parts counted once).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct OpCount {
    /// Multiplications.
    pub mul: u64,
    /// Additions and subtractions.
    pub add: u64,
    /// Negations left standing (at an output).
    pub neg: u64,
}

impl OpCount {
    /// All operations.
    pub fn total(&self) -> u64 {
        self.mul + self.add + self.neg
    }
}

/// The nodes reachable from `roots`, children before parents.
pub fn reachable(arena: &Arena, roots: &[u32]) -> Vec<u32> {
    let nodes = arena.nodes();
    let mut seen = vec![false; nodes.len()];
    let mut stack: Vec<u32> = roots.to_vec();
    while let Some(id) = stack.pop() {
        if std::mem::replace(&mut seen[id as usize], true) {
            continue;
        }
        match nodes[id as usize] {
            Node::Add(a, b) | Node::Mul(a, b) => stack.extend([a, b]),
            Node::Neg(a) => stack.push(a),
            Node::Const(_) | Node::Atom(_) => {}
        }
    }
    // ids are topological: children are made before parents
    (0..nodes.len() as u32)
        .filter(|&k| seen[k as usize])
        .collect()
}

/// Operations to evaluate `roots` with every shared subexpression once (the generated code).
pub fn shared_ops(arena: &Arena, roots: &[u32]) -> OpCount {
    let nodes = arena.nodes();
    let mut c = OpCount::default();
    for id in reachable(arena, roots) {
        match nodes[id as usize] {
            Node::Add(..) => c.add += 1,
            Node::Mul(..) => c.mul += 1,
            Node::Neg(_) if roots.contains(&id) => c.neg += 1,
            _ => {}
        }
    }
    c
}

/// Operations to evaluate `roots` as trees, nothing shared (the expressions written out in
/// full, after the folding of constants). A float: it overflows any integer for long chains.
pub fn tree_ops(arena: &Arena, roots: &[u32]) -> f64 {
    let nodes = arena.nodes();
    let mut size = vec![0.0f64; nodes.len()];
    for id in reachable(arena, roots) {
        size[id as usize] = match nodes[id as usize] {
            Node::Add(a, b) | Node::Mul(a, b) => 1.0 + size[a as usize] + size[b as usize],
            Node::Neg(a) => size[a as usize],
            Node::Const(_) | Node::Atom(_) => 0.0,
        };
    }
    roots.iter().map(|&r| size[r as usize]).sum()
}

/// One generated function: its name, inputs and the roots it returns.
struct Function<'a> {
    name: &'static str,
    doc: &'static str,
    inputs: &'a [Input],
    roots: &'a [u32],
    /// Rust return type shape: rows x columns (`columns == 0`: a vector).
    rows: usize,
    columns: usize,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Input {
    Q,
    Qd,
    Qdd,
    Tau,
}

impl Input {
    fn name(self) -> &'static str {
        match self {
            Input::Q => "q",
            Input::Qd => "qd",
            Input::Qdd => "qdd",
            Input::Tau => "tau",
        }
    }
}

fn literal(x: f64) -> String {
    let s = format!("{x:?}");
    if x < 0.0 { format!("({s})") } else { s }
}

struct Writer<'a> {
    cf: &'a ClosedForm,
    /// Nodes written as an assignment of their own.
    named: Vec<bool>,
}

impl Writer<'_> {
    fn operand(&self, id: u32) -> String {
        let node = self.cf.arena.nodes()[id as usize];
        match node {
            Node::Const(b) => literal(f64::from_bits(b)),
            Node::Atom(a) => self.cf.symbols.text(a).to_lowercase(),
            _ if self.named[id as usize] => format!("v{id}"),
            _ => self.inline(id),
        }
    }

    fn inline(&self, id: u32) -> String {
        let nodes = self.cf.arena.nodes();
        match nodes[id as usize] {
            Node::Add(a, b) => match (nodes[a as usize], nodes[b as usize]) {
                (_, Node::Neg(y)) => format!("({} - {})", self.operand(a), self.operand(y)),
                (Node::Neg(x), _) => format!("({} - {})", self.operand(b), self.operand(x)),
                _ => format!("({} + {})", self.operand(a), self.operand(b)),
            },
            Node::Mul(a, b) => format!("{} * {}", self.operand(a), self.operand(b)),
            Node::Neg(a) => format!("(-{})", self.operand(a)),
            Node::Const(_) | Node::Atom(_) => self.operand(id),
        }
    }
}

fn function(cf: &ClosedForm, f: &Function, lang: Language, prefix: &str, out: &mut String) {
    let nodes = cf.arena.nodes();
    let order = reachable(&cf.arena, f.roots);
    // uses, negations transparent (they are written into their sum)
    let mut uses = vec![0u32; nodes.len()];
    let through = |id: u32| match nodes[id as usize] {
        Node::Neg(x) => x,
        _ => id,
    };
    for &id in &order {
        match nodes[id as usize] {
            Node::Add(a, b) | Node::Mul(a, b) => {
                uses[through(a) as usize] += 1;
                uses[through(b) as usize] += 1;
            }
            Node::Neg(_) | Node::Const(_) | Node::Atom(_) => {}
        }
    }
    for &r in f.roots {
        uses[through(r) as usize] += 2;
    }
    let named: Vec<bool> = (0..nodes.len())
        .map(|k| uses[k] > 1 && matches!(nodes[k], Node::Add(..) | Node::Mul(..)))
        .collect();
    let w = Writer { cf, named };
    let n = cf.dof();
    let params = cf.symbols.parameters();
    let ops = shared_ops(&cf.arena, f.roots);
    let let_kw = match lang {
        Language::Rust => "let",
        Language::C => "const double",
    };
    // signature
    match lang {
        Language::Rust => {
            let _ = writeln!(out, "/// {}", f.doc);
            let _ = writeln!(
                out,
                "/// {} multiplications, {} additions, {} negations.",
                ops.mul, ops.add, ops.neg
            );
            let mut args: Vec<String> = Vec::new();
            if !params.is_empty() {
                args.push(format!("p: &[f64; {}]", params.len()));
            }
            args.extend(
                f.inputs
                    .iter()
                    .map(|i| format!("{}: &[f64; {n}]", i.name())),
            );
            let ret = if f.columns == 0 {
                format!("[f64; {}]", f.rows)
            } else {
                format!("[[f64; {}]; {}]", f.columns, f.rows)
            };
            let _ = writeln!(out, "pub fn {}({}) -> {ret} {{", f.name, args.join(", "));
        }
        Language::C => {
            let _ = writeln!(out, "/* {} */", f.doc);
            let _ = writeln!(
                out,
                "/* {} multiplications, {} additions, {} negations. */",
                ops.mul, ops.add, ops.neg
            );
            let mut args: Vec<String> = Vec::new();
            if !params.is_empty() {
                args.push(format!("const double p[{}]", params.len()));
            }
            args.extend(
                f.inputs
                    .iter()
                    .map(|i| format!("const double {}[{n}]", i.name())),
            );
            let size = f.rows * f.columns.max(1);
            args.push(format!("double out[{size}]"));
            let _ = writeln!(out, "void {prefix}{}({}) {{", f.name, args.join(", "));
        }
    }
    // inputs the outputs do not depend on
    let used = |input: Input| {
        order.iter().any(|&id| match nodes[id as usize] {
            Node::Atom(a) => matches!(
                (input, cf.symbols.get(a)),
                (
                    Input::Q,
                    Symbol::Cos { .. } | Symbol::Sin { .. } | Symbol::Position { .. }
                ) | (Input::Qd, Symbol::Velocity { .. })
                    | (Input::Qdd, Symbol::Acceleration { .. })
                    | (Input::Tau, Symbol::Drive { .. })
            ),
            _ => false,
        })
    };
    for &input in f.inputs.iter().filter(|&&i| !used(i)) {
        let _ = match lang {
            Language::Rust => writeln!(out, "    let _ = {};", input.name()),
            Language::C => writeln!(out, "    (void){};", input.name()),
        };
    }
    // atoms
    for &id in &order {
        if let Node::Atom(a) = nodes[id as usize] {
            let name = cf.symbols.text(a).to_lowercase();
            let value = match cf.symbols.get(a) {
                Symbol::Cos { joint } => match lang {
                    Language::Rust => format!("q[{joint}].cos()"),
                    Language::C => format!("cos(q[{joint}])"),
                },
                Symbol::Sin { joint } => match lang {
                    Language::Rust => format!("q[{joint}].sin()"),
                    Language::C => format!("sin(q[{joint}])"),
                },
                Symbol::Position { joint } => format!("q[{joint}]"),
                Symbol::Velocity { joint } => format!("qd[{joint}]"),
                Symbol::Acceleration { joint } => format!("qdd[{joint}]"),
                Symbol::Drive { joint } => format!("tau[{joint}]"),
                Symbol::Parameter { .. } => {
                    let k = params.iter().position(|&p| p == a).expect("a parameter");
                    format!("p[{k}]")
                }
            };
            let _ = writeln!(out, "    {let_kw} {name} = {value};");
        }
    }
    for &id in &order {
        if w.named[id as usize] {
            let _ = writeln!(out, "    {let_kw} v{id} = {};", w.inline(id));
        }
    }
    let root = |r: u32| match nodes[r as usize] {
        Node::Neg(x) => format!("-{}", w.operand(x)),
        _ => w.operand(r),
    };
    match lang {
        Language::Rust => {
            let body = if f.columns == 0 {
                f.roots
                    .iter()
                    .map(|&r| root(r))
                    .collect::<Vec<_>>()
                    .join(", ")
            } else {
                f.roots
                    .chunks(f.columns)
                    .map(|row| {
                        let row: Vec<String> = row.iter().map(|&r| root(r)).collect();
                        format!("[{}]", row.join(", "))
                    })
                    .collect::<Vec<_>>()
                    .join(", ")
            };
            let _ = writeln!(out, "    [{body}]\n}}\n");
        }
        Language::C => {
            for (k, &r) in f.roots.iter().enumerate() {
                let _ = writeln!(out, "    out[{k}] = {};", root(r));
            }
            let _ = writeln!(out, "}}\n");
        }
    }
}

/// The source of the generated functions: `inverse_dynamics(q, qd, qdd)`, `mass_matrix(q)`,
/// `rhs(q, qd, tau)` (`B`) and `reactions(q, qd, qdd)`, with a leading `p` (the parameter
/// values, in the order of `PARAMETERS`) when parameters are symbolic. C function names take
/// `prefix`.
pub fn generate(cf: &ClosedForm, lang: Language, prefix: &str) -> String {
    let n = cf.dof();
    let params = cf.symbols.parameters();
    let mut out = String::new();
    let kinds: String = cf
        .kinds
        .iter()
        .map(|k| match k {
            tellegen_dynamics::JointKind::Revolute => 'R',
            tellegen_dynamics::JointKind::Prismatic => 'P',
        })
        .collect();
    let (open, close) = match lang {
        Language::Rust => ("//", ""),
        Language::C => ("/*", " */"),
    };
    let _ = writeln!(
        out,
        "{open} Generated by `tellegen closed-form` from model `{}` ({n} joints, {kinds}).{close}",
        cf.model
    );
    let _ = writeln!(
        out,
        "{open} The energy-graph procedure run on symbols; do not edit.{close}"
    );
    let quoted: Vec<String> = params
        .iter()
        .map(|&a| format!("\"{}\"", cf.symbols.text(a)))
        .collect();
    let values: Vec<String> = params
        .iter()
        .map(|&a| match cf.symbols.get(a) {
            Symbol::Parameter { value, .. } => format!("{value:?}"),
            _ => unreachable!("parameters() returns parameters"),
        })
        .collect();
    match lang {
        Language::Rust => {
            let _ = writeln!(out, "\n/// Number of joints.\npub const DOF: usize = {n};");
            if !params.is_empty() {
                let k = params.len();
                let _ = writeln!(
                    out,
                    "/// The symbolic parameters, in the order of the `p` argument.\n\
                     pub const PARAMETERS: [&str; {k}] = [{}];\n\
                     /// The model's values of `PARAMETERS`.\n\
                     pub const VALUES: [f64; {k}] = [{}];",
                    quoted.join(", "),
                    values.join(", ")
                );
            }
            out.push('\n');
        }
        Language::C => {
            let _ = writeln!(out, "\n#include <math.h>\n");
            let _ = writeln!(out, "#define {}DOF {n}", prefix.to_uppercase());
            if !params.is_empty() {
                let _ = writeln!(
                    out,
                    "/* parameters, in the order of p: {} */",
                    quoted.join(", ")
                );
                let _ = writeln!(
                    out,
                    "static const double {prefix}values[{}] = {{{}}};",
                    params.len(),
                    values.join(", ")
                );
            }
            out.push('\n');
        }
    }
    let reactions: Vec<u32> = cf.reactions.iter().flatten().copied().collect();
    let functions = [
        Function {
            name: "inverse_dynamics",
            doc: "Inverse dynamics: the drive torques (forces) `T = A(q) q'' + h(q, q')`.",
            inputs: &[Input::Q, Input::Qd, Input::Qdd],
            roots: &cf.tau,
            rows: n,
            columns: 0,
        },
        Function {
            name: "mass_matrix",
            doc: "The mass matrix `A(q)`, row-major.",
            inputs: &[Input::Q],
            roots: &cf.mass_matrix,
            rows: n,
            columns: n,
        },
        Function {
            name: "rhs",
            doc: "The right-hand side `B(q, q', T) = T - h(q, q')` of `A q'' = B`.",
            inputs: &[Input::Q, Input::Qd, Input::Tau],
            roots: &cf.rhs,
            rows: n,
            columns: 0,
        },
        Function {
            name: "reactions",
            doc: "Joint reactions at `C_{i-1,i}` on link i, joint frame i: `[fx, fy, fz, nx, ny, nz]` per joint.",
            inputs: &[Input::Q, Input::Qd, Input::Qdd],
            roots: &reactions,
            rows: n,
            columns: 6,
        },
    ];
    for f in &functions {
        function(cf, f, lang, prefix, &mut out);
    }
    out
}
