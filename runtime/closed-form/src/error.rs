/// Errors of the closed-form derivation and its printers.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// A model with more joints than the symbolic path takes.
    #[error(
        "model `{model}` has {n} joints; the symbolic path takes at most {limit} \
         (its expression graph grows as n^3, its expanded polynomials exponentially)"
    )]
    TooManyJoints {
        /// The model's name.
        model: String,
        /// Its joints.
        n: usize,
        /// The most the symbolic path takes.
        limit: usize,
    },
    /// An expanded polynomial too large to print.
    #[error(
        "the expanded form of {element} has more than {limit} terms: print the model as \
         generated code (--format rust or c), which keeps the shared subexpressions"
    )]
    ExpansionTooLarge {
        /// The element (`T_2`, `a_12`, ...).
        element: String,
        /// The most terms printed.
        limit: usize,
    },
    /// A joint with a rotor inertia, which the paper's rigid-body closed form has no term for.
    #[error(
        "model `{model}`: joint `{joint}` has a rotor inertia (armature {armature} kg m^2); the \
         closed form is the paper's, of rigid bodies only: give the model without it"
    )]
    Armature {
        /// The model's name.
        model: String,
        /// The joint's name.
        joint: String,
        /// Its rotor inertia \[kg m^2\].
        armature: f64,
    },
    /// A kinematic tree: the closed form is derived from the chain's energy graph.
    #[error(transparent)]
    Model(#[from] tellegen_dynamics::Error),
}

/// The closed form's results.
pub type Result<T> = std::result::Result<T, Error>;
