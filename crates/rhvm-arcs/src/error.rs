use thiserror::Error;

/// Errors from `rhvm-arcs`.
#[derive(Debug, Error, Clone, PartialEq)]
#[non_exhaustive]
pub enum ArcsError {
    /// A parameter is out of its valid range.
    #[error("invalid parameter `{name}`: {reason}")]
    InvalidParameter {
        /// The parameter's name.
        name: &'static str,
        /// What is wrong with it.
        reason: String,
    },
    /// A training set or a batch of descriptors is empty.
    #[error("empty data: {what}")]
    EmptyData {
        /// What was empty.
        what: &'static str,
    },
    /// A descriptor row has the wrong number of columns.
    #[error("row {row} has {found} columns, expected {expected}")]
    RaggedRow {
        /// Index of the offending row.
        row: usize,
        /// Its length.
        found: usize,
        /// The length of the first row (or the model's dimension).
        expected: usize,
    },
    /// A descriptor contains NaN or ±∞.
    #[error("non-finite value in row {row}, column {col}")]
    NonFinite {
        /// Row of the value.
        row: usize,
        /// Column of the value.
        col: usize,
    },
    /// A vector given to a model or scaler has the wrong length.
    #[error("dimension mismatch: expected {expected} values, got {found}")]
    DimensionMismatch {
        /// Expected length.
        expected: usize,
        /// Length received.
        found: usize,
    },
    /// The numbers of labels and of rows differ.
    #[error("{labels} labels for {rows} rows")]
    LabelCount {
        /// Number of labels.
        labels: usize,
        /// Number of rows.
        rows: usize,
    },
    /// The training set has no positive (blow) samples.
    #[error("training set has no positive (blow) samples")]
    NoPositives,
    /// The training set has no negative samples.
    #[error("training set has no negative samples (a single class)")]
    NoNegatives,
    /// Too few samples of a class for the requested cross-validation.
    #[error("only {found} {class} samples after resampling, need at least {needed} (one per fold)")]
    TooFewSamples {
        /// `"positive"` or `"negative"`.
        class: &'static str,
        /// Number available.
        found: usize,
        /// Number needed.
        needed: usize,
    },
    /// A model file is not valid JSON or not a JSON object.
    #[error("model file is not valid JSON: {0}")]
    ModelJson(String),
    /// A model file has an unsupported format version.
    #[error("model format version {found} is not supported (this build reads version {expected})")]
    ModelVersion {
        /// Version found in the file (0 if absent or not an integer).
        found: u64,
        /// Version this build reads and writes.
        expected: u64,
    },
    /// A model file has a missing, mistyped or inconsistent field.
    #[error("corrupt model field `{field}`: {reason}")]
    ModelCorrupt {
        /// Field name.
        field: String,
        /// What is wrong with it.
        reason: String,
    },
    /// A malformed line in a labels CSV.
    #[error("labels line {line}: {reason}")]
    LabelParse {
        /// 1-based line number.
        line: usize,
        /// What is wrong with it.
        reason: String,
    },
    /// A label points at frames beyond its clip.
    #[error("labels line {line}: clip `{clip}` has {frames} frames, the label ends at frame {frame}")]
    LabelBeyondClip {
        /// 1-based line number (0 for labels made in code).
        line: usize,
        /// The clip.
        clip: String,
        /// The label's last frame.
        frame: usize,
        /// Frames in the clip.
        frames: usize,
    },
    /// A label's box is not inside its clip's frames.
    #[error("labels line {line}: box {bbox:?} of clip `{clip}` is not inside its {width}×{height} frames")]
    LabelOutsideImage {
        /// 1-based line number (0 for labels made in code).
        line: usize,
        /// The clip.
        clip: String,
        /// The box `[x, y, w, h]`.
        bbox: [u32; 4],
        /// Frame width.
        width: u32,
        /// Frame height.
        height: u32,
    },
    /// A frame that cannot be processed (empty, a changed size, a bad homography).
    #[error("frame {index}: {reason}")]
    Frame {
        /// Index of the frame in its stream.
        index: usize,
        /// What is wrong.
        reason: String,
    },
    /// A file that cannot be read or written.
    #[error("{path}: {reason}")]
    Io {
        /// The file.
        path: String,
        /// The I/O error.
        reason: String,
    },
}
