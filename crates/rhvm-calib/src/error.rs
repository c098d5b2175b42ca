use thiserror::Error;

/// Errors from `rhvm-calib`.
#[derive(Debug, Error, Clone, PartialEq)]
#[non_exhaustive]
pub enum CalibError {
    /// A parameter is out of its valid range.
    #[error("invalid parameter `{name}`: {reason}")]
    InvalidParameter {
        /// The parameter's name.
        name: &'static str,
        /// What is wrong with it.
        reason: String,
    },
}
