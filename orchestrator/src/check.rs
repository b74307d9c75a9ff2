//! `orchestrator check`: the scenario and the sections of the nodes the tttz programs serve,
//! checked without starting anything (a node a scenario names by `program` checks its own
//! section when it starts).

use tttz_node::SolverError;
use tttz_protocol::Role;

use crate::scenario::{Program, Scenario};

/// Parse every built-in node's section with its model's parser; the first error names the field.
pub fn check_sections(scenario: &Scenario) -> Result<(), SolverError> {
    for node in &scenario.nodes {
        if !matches!(node.program, Program::Sibling(_)) {
            continue;
        }
        match (node.role, node.model.as_str()) {
            (Role::Vehicle, "crh2") => drop(vehicle_node::crh2::Crh2Section::parse(&node.section)?),
            (Role::Track, "slab_track" | "rail_beam") => drop(track_node::section::SlabTrackSection::parse(&node.section)?),
            (Role::Soil, "continuum") => {
                let s: soil_node::continuum::ContinuumSection =
                    toml::from_str(&node.section).map_err(|e| SolverError::config("soil", e.message().to_string()))?;
                s.newmark.validate().map_err(|r| SolverError::config("soil.newmark", r))?;
            }
            (Role::Settlement, "li_selig") => drop(settlement_node::node::SettlementSection::parse(&node.section)?),
            _ => {}
        }
    }
    tttz_node::interfaces::SupportInterface::parse(&scenario.interfaces)?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::path::PathBuf;

    #[test]
    fn built_in_sections_pass_and_a_bad_one_names_its_field() {
        for (name, text, _) in crate::scenario::BUILT_IN {
            let s = Scenario::parse(text, PathBuf::from(".")).unwrap();
            check_sections(&s).unwrap_or_else(|e| panic!("{name}: {e}"));
        }
        let text = crate::scenario::built_in("quick").unwrap().replace("threshold = 0.2e-3", "threshold = -1.0");
        let e = check_sections(&Scenario::parse(&text, PathBuf::from(".")).unwrap()).unwrap_err();
        assert!(e.to_string().contains("settlement.threshold"), "{e}");
        let text = crate::scenario::built_in("quick").unwrap().replace("[settlement]\n", "[settlement.layers.body]\na_percent = 0.85\nb = 0.14\nm = 1.16\nstatic_strength = -5.0\n[settlement]\n");
        let e = check_sections(&Scenario::parse(&text, PathBuf::from(".")).unwrap()).unwrap_err();
        assert!(e.to_string().contains("settlement.layers.body"), "{e}");
    }
}
