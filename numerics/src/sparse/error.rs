//! What can go wrong in assembling, factorising and stepping a sparse system.

#[derive(Debug, thiserror::Error)]
pub enum SparseError {
    #[error("matrix assembly failed: {0}")]
    Assembly(String),
    #[error("the {what} matrix is not positive definite (pivot {index}): check supports and parameters")]
    NotPositiveDefinite { what: &'static str, index: usize },
    #[error("sparse factorisation failed: {0}")]
    Factorisation(String),
    #[error("the {what} factor needs {:.1} GB, {:.1} GB of memory are available: use a coarser mesh", *needed as f64 / 1e9, *available as f64 / 1e9)]
    TooLarge { what: &'static str, needed: usize, available: usize },
    #[error("the refined {what} solve did not converge: a correction of {change:.1e} of the solution after {passes} passes (the f32 factor is too inexact for this matrix: use factor_precision = \"double\")")]
    Refinement { what: &'static str, change: f64, passes: usize },
    #[error("the {what} factor could not wait on disk or be read back (in {}): {reason}", std::env::temp_dir().display())]
    Spill { what: &'static str, reason: String },
    #[error("the system is factorised for dt = {factorised} s, asked to step {asked} s")]
    StepMismatch { factorised: f64, asked: f64 },
}

impl SparseError {
    /// The error of a factor that could not be written to or read back from its temporary file.
    pub fn spill(what: &'static str) -> impl FnOnce(std::io::Error) -> SparseError {
        move |e| SparseError::Spill { what, reason: e.to_string() }
    }
}
