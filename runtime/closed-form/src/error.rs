/// Errors of the closed-form derivation and its printers.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    #[error(
        "model `{model}` has {n} joints; the symbolic path takes at most {limit} \
         (its expression graph grows as n^3, its expanded polynomials exponentially)"
    )]
    TooManyJoints {
        model: String,
        n: usize,
        limit: usize,
    },
    #[error(
        "the expanded form of {element} has more than {limit} terms: print the model as \
         generated code (--format rust or c), which keeps the shared subexpressions"
    )]
    ExpansionTooLarge { element: String, limit: usize },
    #[error(
        "model `{model}`: joint `{joint}` has a rotor inertia (armature {armature} kg m^2); the \
         closed form is the paper's, of rigid bodies only: give the model without it"
    )]
    Armature {
        model: String,
        joint: String,
        armature: f64,
    },
    /// A kinematic tree: the closed form is derived from the chain's energy graph.
    #[error(transparent)]
    Model(#[from] tellegen_dynamics::Error),
}

pub type Result<T> = std::result::Result<T, Error>;
