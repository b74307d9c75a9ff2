//! What the orchestrator's benches read from a run: a node's seconds and DOFs from its
//! summary, the peak of a record series.

use orchestrator::results::{NodeSummary, Summary};

pub fn node<'a>(s: &'a Summary, role: &str) -> Option<&'a NodeSummary> {
    s.nodes.iter().find(|n| format!("{:?}", n.role).to_lowercase() == role)
}

pub fn node_seconds(s: &Summary, role: &str) -> f64 {
    node(s, role).map_or(0.0, |n| n.seconds)
}

#[allow(dead_code)]
pub fn node_dofs(s: &Summary, role: &str) -> usize {
    node(s, role).map_or(0, |n| n.dofs)
}

/// Largest absolute value of the record series of `role` (`records/<role>.parquet`) whose
/// name passes `pick`.
pub fn peak_of(dir: &std::path::Path, role: &str, pick: impl Fn(&str) -> bool) -> f64 {
    let table = tttz_table::read(&dir.join("records").join(format!("{role}.parquet"))).expect("records");
    let columns: Vec<&[f64]> = table.names.iter().filter(|n| pick(n)).map(|n| table.column(n).expect("a named column")).collect();
    assert!(!columns.is_empty(), "{role} records no such series");
    columns.iter().flat_map(|c| c.iter()).fold(0.0, |m, v| m.max(v.abs()))
}
