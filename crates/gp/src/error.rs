//! What can go wrong in the GP engine.

/// Errors of the GP engine. Each names the offending value.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum GpError {
    /// An input point has the wrong number of coordinates.
    #[error("input has {got} coordinates, the model has {expected}")]
    Dimension {
        /// Coordinates expected.
        expected: usize,
        /// Coordinates given.
        got: usize,
    },
    /// An input or a target is NaN or infinite.
    #[error("{what} is not finite: {value}")]
    NotFinite {
        /// Which value.
        what: &'static str,
        /// The value.
        value: f64,
    },
    /// A hyperparameter is out of range.
    #[error("hyperparameter {name} = {value} is invalid: {reason}")]
    Hyperparameter {
        /// Its name.
        name: String,
        /// Its value.
        value: f64,
        /// What is required.
        reason: &'static str,
    },
    /// An option is invalid.
    #[error("option {name} = {value} is invalid: {reason}")]
    Option {
        /// Its name.
        name: &'static str,
        /// Its value.
        value: f64,
        /// What is required.
        reason: &'static str,
    },
    /// The covariance matrix stayed non-positive-definite with the largest jitter tried.
    #[error(
        "covariance of {samples} samples is not positive definite even with jitter {jitter:e}"
    )]
    NotPositiveDefinite {
        /// Samples in the model.
        samples: usize,
        /// Largest jitter added to the diagonal.
        jitter: f64,
    },
    /// A sample index does not exist.
    #[error("sample index {index} out of range for {samples} samples")]
    NoSuchSample {
        /// The index.
        index: usize,
        /// Samples in the model.
        samples: usize,
    },
    /// A saved model is inconsistent.
    #[error("saved model is invalid: {0}")]
    InvalidState(String),
}
