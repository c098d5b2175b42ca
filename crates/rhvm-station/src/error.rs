use thiserror::Error;

/// Errors from `rhvm-station`.
#[derive(Debug, Error, Clone, PartialEq)]
#[non_exhaustive]
pub enum StationError {
    /// A parameter is out of its valid range.
    #[error("invalid parameter `{name}`: {reason}")]
    InvalidParameter {
        /// The parameter's name.
        name: &'static str,
        /// What is wrong with it.
        reason: String,
    },
    /// A camera specification (`sim:<preset>`) that cannot be used.
    #[error("camera `{spec}`: {reason}")]
    Camera {
        /// The specification as given.
        spec: String,
        /// Why it cannot be used.
        reason: String,
    },
    /// A stage of the processing pipeline failed (simulator, horizon
    /// tracker, ranging, dehazing, encoder).
    #[error("pipeline stage {stage}: {reason}")]
    Pipeline {
        /// The stage.
        stage: &'static str,
        /// The underlying error.
        reason: String,
    },
    /// A file or socket operation failed.
    #[error("{what}: {reason}")]
    Io {
        /// What was being done (with the path or address).
        what: String,
        /// The operating system's message.
        reason: String,
    },
    /// A path that would leave its folder (`..`, an absolute path, a
    /// separator or a symbolic link out of it).
    #[error("path `{0}` is not inside the evidence folder")]
    PathEscape(String),
    /// TLS set-up failed (bad certificate or key).
    #[error("TLS: {0}")]
    Tls(String),
    /// A control command that is malformed or not allowed.
    #[error("command rejected: {0}")]
    Command(String),
}

impl StationError {
    pub(crate) fn io(what: impl Into<String>, e: &std::io::Error) -> Self {
        Self::Io { what: what.into(), reason: e.to_string() }
    }
    pub(crate) fn stage(stage: &'static str, e: impl std::fmt::Display) -> Self {
        Self::Pipeline { stage, reason: e.to_string() }
    }
}
