//! # rhvm-arcs
//!
//! ARCS, the automated recognition of whale blows in thermal video (thesis
//! chapter 6): event extraction over MSER tracks, event descriptors,
//! imbalanced-data cleaning, an RBF SVM, ROC analysis and an online blow
//! detector.

mod error;

pub use error::ArcsError;

/// Convenient result alias for this crate.
pub type Result<T, E = ArcsError> = std::result::Result<T, E>;
