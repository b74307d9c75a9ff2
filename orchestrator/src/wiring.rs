//! Port wiring: copy plans from one node's output vector to another's input vector, built once
//! from the ports the nodes declared (names from `tttz_protocol::ports`).

use std::ops::Range;

use tttz_protocol::ports::{self, Quantity};
use tttz_protocol::{PortSpec, Role};

use crate::error::RunError;
use crate::scenario::ScenarioError;

/// Byte-free description of one vector's layout: port name and its range.
pub fn layout(ports: &[PortSpec]) -> Vec<(&str, Range<usize>)> {
    let mut at = 0;
    ports
        .iter()
        .map(|p| {
            let r = at..at + p.len;
            at += p.len;
            (p.name.as_str(), r)
        })
        .collect()
}

/// Which copies turn a source vector into (part of) a destination vector.
#[derive(Debug, Clone, Default)]
pub struct Plan {
    copies: Vec<(Range<usize>, Range<usize>)>,
}

impl Plan {
    /// Every port of `to` that `from` also has is copied; lengths must agree.
    pub fn between(from: (&str, &[PortSpec]), to: (&str, &[PortSpec])) -> Result<Plan, RunError> {
        let src = layout(from.1);
        let mut copies = Vec::new();
        for (name, dst) in layout(to.1) {
            if let Some((_, s)) = src.iter().find(|(n, _)| *n == name) {
                if s.len() != dst.len() {
                    return Err(RunError::Scenario(ScenarioError {
                        field: "(ports)".into(),
                        reason: format!("port `{name}`: the {} has {} values, the {} expects {}", from.0, s.len(), to.0, dst.len()),
                    }));
                }
                copies.push((s.clone(), dst));
            }
        }
        Ok(Plan { copies })
    }

    pub fn apply(&self, src: &[f64], dst: &mut [f64]) {
        for (s, d) in &self.copies {
            dst[d.clone()].copy_from_slice(&src[s.clone()]);
        }
    }

    pub fn is_empty(&self) -> bool {
        self.copies.is_empty()
    }
}

/// The ports of `consumer` that `producer` feeds: the layout of an iterated interface vector.
pub fn shared_ports(producer: &[PortSpec], consumer: &[PortSpec]) -> Vec<PortSpec> {
    consumer.iter().filter(|c| producer.iter().any(|p| p.name == c.name)).cloned().collect()
}

/// Whether the coupling iterates a port's entries. Positions (where each wheel is) are not
/// iterated: the vehicle gives them exactly, independent of the other entries, so the next
/// iterate takes them from the latest image as they are. An accelerator that mixed them with
/// the forces could move a wheel by its learned cross terms (off the track: no rail under it,
/// a spurious fixed point at 1.8 MN), and untested entries would never call it back.
pub fn iterated(port: &PortSpec) -> bool {
    ports::flow_of(&port.name).map(|f| f.quantity) != Some(Quantity::Position)
}

/// Scaling weight and convergence-test flag of each entry of an interface vector. Velocities
/// are weighted by `dt/2`, the displacement change a velocity change makes over one
/// average-acceleration Newmark step, and are not tested (they follow the displacement).
pub fn weights(ports: &[PortSpec], dt: f64) -> (Vec<f64>, Vec<bool>) {
    let (mut w, mut tested) = (Vec::new(), Vec::new());
    for p in ports {
        let (weight, test) = match ports::flow_of(&p.name).map(|f| f.quantity) {
            Some(Quantity::Velocity) => (0.5 * dt, false),
            // Positions do not change within an instant; they take no part in the test.
            Some(Quantity::Position) => (1.0, false),
            _ => (1.0, true),
        };
        w.extend(std::iter::repeat_n(weight, p.len));
        tested.extend(std::iter::repeat_n(test, p.len));
    }
    (w, tested)
}

/// Input ports of a node that nobody in the graph feeds (they stay zero); for the run log.
pub fn unfed_inputs(role: Role, inputs: &[PortSpec], present: &[Role]) -> Vec<String> {
    inputs
        .iter()
        .filter(|p| match ports::flow_of(&p.name) {
            Some(flow) => flow.to == role && !present.contains(&flow.from),
            None => false,
        })
        .map(|p| p.name.clone())
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn p(name: &str, len: usize) -> PortSpec {
        PortSpec::new(name, len)
    }

    #[test]
    fn plans_copy_matching_ports_and_reject_length_mismatch() {
        let from = [p("a", 2), p("b", 1)];
        let to = [p("c", 1), p("a", 2)];
        let plan = Plan::between(("soil node", &from), ("track node", &to)).unwrap();
        let mut dst = [0.0; 3];
        plan.apply(&[1.0, 2.0, 3.0], &mut dst);
        assert_eq!(dst, [0.0, 1.0, 2.0]);
        let bad = [p("a", 3)];
        let e = Plan::between(("soil node", &from), ("track node", &bad)).unwrap_err();
        assert!(e.to_string().contains("port `a`"), "{e}");
    }
}
