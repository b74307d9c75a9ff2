//! The tttz orchestrator: the master process of the co-simulation.
//!
//! Pipeline, one module per stage: [`scenario`] (parse and check) → [`supervisor`] (start the
//! node processes, handshake, supervise) → [`multirate`] (Algorithm 2: time marching with
//! interface iterations from [`coupling`], port wiring from [`wiring`]) → [`results`] (files).
//! [`run`] strings them together; [`subsystem`] is the seam that lets the same master drive
//! nodes in other processes or in this one.

pub mod calibrate;
pub mod check;
pub mod coupling;
pub mod depth_profiles;
pub mod error;
pub mod jump_record;
pub mod multirate;
pub mod passage_prediction;
pub mod report;
pub mod results;
pub mod run;
pub mod scenario;
pub mod soil_mesh;
pub mod study;
pub mod sweep;
pub mod subsystem;
pub mod supervisor;
pub mod wiring;

/// Print a line on stdout, as `println!` does, but a closed stdout (`orchestrator check | head
/// -1`) is not an error: a run goes on, its results on disk, instead of panicking with its
/// nodes still up.
#[macro_export]
macro_rules! say {
    () => {
        $crate::print_line(format_args!(""))
    };
    ($($t:tt)*) => {
        $crate::print_line(format_args!($($t)*))
    };
}

/// [`say!`] without the line's end, as `print!`.
#[macro_export]
macro_rules! say_part {
    ($($t:tt)*) => {
        $crate::print_part(format_args!($($t)*))
    };
}

#[doc(hidden)]
pub fn print_line(line: std::fmt::Arguments) {
    use std::io::Write;
    let _ = writeln!(std::io::stdout().lock(), "{line}");
}

#[doc(hidden)]
pub fn print_part(text: std::fmt::Arguments) {
    use std::io::Write;
    let mut out = std::io::stdout().lock();
    let _ = write!(out, "{text}").and_then(|_| out.flush());
}

pub use error::RunError;
pub use scenario::Scenario;
