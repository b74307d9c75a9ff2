//! Integration tests: the whole process graph, spawned from the built binaries.

mod calibrate;
mod check;
mod coupling;
mod faults;
mod study;
mod spatial;
mod sweep;
mod track;
