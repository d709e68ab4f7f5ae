//! # tellegen-closed-form
//!
//! The equations of motion `A(q) q'' = B(q, q', T)` of an open chain or a kinematic tree in closed form, derived by
//! the paper's graph procedure itself: the reference path of `tellegen_dynamics::paper`, generic
//! over its scalar, is run on symbols ([`expr::Expr`], a hash-consed expression graph that
//! folds constants and shares common subexpressions as it is built).
//!
//! * [`derive()`]: torques, `A`, `B` and the joint reactions as roots of one expression graph,
//!   in `cq_i`, `sq_i`, `q'_i`, `q''_i`, `T_i` and the model parameters (each class symbolic
//!   or a number, [`Options`]);
//! * [`poly`]: the canonical expanded form (like terms collected, `sq_i^2 = 1 - cq_i^2`);
//! * [`print`](mod@print): text and LaTeX in the paper's notation (`M_i = sum_{j>=i} m_j`);
//! * [`codegen`]: Rust and C functions for the inverse dynamics, `A`, `B` and the reactions,
//!   one assignment per shared subexpression.

pub mod codegen;
pub mod derive;
pub mod error;
pub mod expr;
pub mod poly;
pub mod print;
pub mod symbols;

pub use derive::{ClosedForm, MAX_DOF, Options, derive};
pub use error::{Error, Result};
pub use symbols::{ParamClass, Symbol, Symbols};
