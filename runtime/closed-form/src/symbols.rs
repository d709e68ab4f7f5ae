//! The atoms of the closed form: joint-state symbols and (optionally) model parameters, with
//! their names in text, LaTeX and generated code. Joints are numbered from 1 in every name, as
//! in the paper (`cq_1 = cos q_1`).

use crate::expr::AtomId;

/// What an atom stands for. `joint` is 0-based.
#[derive(Debug, Clone, PartialEq)]
pub enum Symbol {
    /// `cq_i = cos q_i` of a revolute joint.
    Cos {
        /// The joint (0-based).
        joint: usize,
    },
    /// `sq_i = sin q_i`.
    Sin {
        /// The joint (0-based).
        joint: usize,
    },
    /// `q_i`, the displacement of a prismatic joint.
    Position {
        /// The joint (0-based).
        joint: usize,
    },
    /// `q'_i`.
    Velocity {
        /// The joint (0-based).
        joint: usize,
    },
    /// `q''_i`.
    Acceleration {
        /// The joint (0-based).
        joint: usize,
    },
    /// The drive torque (force) `T_i`.
    Drive {
        /// The joint (0-based).
        joint: usize,
    },
    /// A model parameter kept symbolic, with the model's value.
    Parameter {
        /// Its class.
        class: ParamClass,
        /// The joint (or link) it belongs to (0-based).
        joint: usize,
        /// `x`, `y`, `z`, `xx`, `xy`, ... (empty for a mass).
        component: &'static str,
        /// The model's value.
        value: f64,
    },
}

/// The kinds of model parameters that can be kept symbolic.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum ParamClass {
    /// `m_i`.
    Mass,
    /// `p_{i,x}`: the placement of joint frame i in frame i-1 (link lengths, offsets).
    Length,
    /// `c_{i,x}`: centre of mass of link i, joint frame i.
    Com,
    /// `I_{i,xx}`: inertia of link i about its centre of mass, joint-frame axes.
    Inertia,
}

impl ParamClass {
    /// Every class.
    pub const ALL: [ParamClass; 4] = [
        ParamClass::Mass,
        ParamClass::Length,
        ParamClass::Com,
        ParamClass::Inertia,
    ];

    /// The name on the command line.
    pub fn name(self) -> &'static str {
        match self {
            ParamClass::Mass => "mass",
            ParamClass::Length => "length",
            ParamClass::Com => "com",
            ParamClass::Inertia => "inertia",
        }
    }
}

/// The atom table of one derivation.
#[derive(Debug, Clone, Default)]
pub struct Symbols {
    symbols: Vec<Symbol>,
}

impl Symbols {
    pub(crate) fn push(&mut self, s: Symbol) -> AtomId {
        self.symbols.push(s);
        (self.symbols.len() - 1) as AtomId
    }

    /// What atom `a` stands for.
    pub fn get(&self, a: AtomId) -> &Symbol {
        &self.symbols[a as usize]
    }

    /// Every atom, with what it stands for.
    pub fn iter(&self) -> impl Iterator<Item = (AtomId, &Symbol)> {
        self.symbols
            .iter()
            .enumerate()
            .map(|(k, s)| (k as AtomId, s))
    }

    /// The cosine atom of the same joint as the sine atom `a` (for `s^2 = 1 - c^2`).
    pub fn cos_of_sin(&self, a: AtomId) -> Option<AtomId> {
        match self.get(a) {
            Symbol::Sin { joint } => self
                .iter()
                .find(|(_, s)| **s == Symbol::Cos { joint: *joint })
                .map(|(k, _)| k),
            _ => None,
        }
    }

    /// The symbolic parameters in atom order, as the generated code's parameter array.
    pub fn parameters(&self) -> Vec<AtomId> {
        self.iter()
            .filter(|(_, s)| matches!(s, Symbol::Parameter { .. }))
            .map(|(k, _)| k)
            .collect()
    }

    /// Plain-text name (also the variable name in generated code): `cq1`, `sq1`, `q1`, `dq1`,
    /// `ddq1`, `T1`, `m1`, `px2`, `cx1`, `Ixx1`.
    pub fn text(&self, a: AtomId) -> String {
        match self.get(a) {
            Symbol::Cos { joint } => format!("cq{}", joint + 1),
            Symbol::Sin { joint } => format!("sq{}", joint + 1),
            Symbol::Position { joint } => format!("q{}", joint + 1),
            Symbol::Velocity { joint } => format!("dq{}", joint + 1),
            Symbol::Acceleration { joint } => format!("ddq{}", joint + 1),
            Symbol::Drive { joint } => format!("T{}", joint + 1),
            Symbol::Parameter {
                class,
                joint,
                component,
                ..
            } => {
                let prefix = match class {
                    ParamClass::Mass => "m",
                    ParamClass::Length => "p",
                    ParamClass::Com => "c",
                    ParamClass::Inertia => "I",
                };
                format!("{prefix}{component}{}", joint + 1)
            }
        }
    }

    /// LaTeX: `cq_{1}`, `\dot{q}_{1}`, `p_{2,x}`, `I_{1,zz}`.
    pub fn latex(&self, a: AtomId) -> String {
        match self.get(a) {
            Symbol::Cos { joint } => format!("cq_{{{}}}", joint + 1),
            Symbol::Sin { joint } => format!("sq_{{{}}}", joint + 1),
            Symbol::Position { joint } => format!("q_{{{}}}", joint + 1),
            Symbol::Velocity { joint } => format!("\\dot{{q}}_{{{}}}", joint + 1),
            Symbol::Acceleration { joint } => format!("\\ddot{{q}}_{{{}}}", joint + 1),
            Symbol::Drive { joint } => format!("T_{{{}}}", joint + 1),
            Symbol::Parameter {
                class,
                joint,
                component,
                ..
            } => match class {
                ParamClass::Mass => format!("m_{{{}}}", joint + 1),
                ParamClass::Length => format!("p_{{{},{component}}}", joint + 1),
                ParamClass::Com => format!("c_{{{},{component}}}", joint + 1),
                ParamClass::Inertia => format!("I_{{{},{component}}}", joint + 1),
            },
        }
    }

    /// Whether the atom is a model parameter (its value is fixed while the arm moves).
    pub fn is_parameter(&self, a: AtomId) -> bool {
        matches!(self.get(a), Symbol::Parameter { .. })
    }

    /// The link whose mass atom `a` is, if it is a symbolic mass.
    pub fn is_mass(&self, a: AtomId) -> Option<usize> {
        match self.get(a) {
            Symbol::Parameter {
                class: ParamClass::Mass,
                joint,
                ..
            } => Some(*joint),
            _ => None,
        }
    }
}
