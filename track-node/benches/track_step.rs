//! Cost of one vehicle-track step of the track node alone, on the default scenario's track
//! (224 m, 24 wheels of 3 cars at 70 kN, Robin exchange with the soil at rest): the beam
//! track, plates over the transition (`plate_region = [0, 40]`, the default's) and plates everywhere, side
//! by side (issue 17). Per step one trial with a fresh history load and two repeated trials
//! (the contact and track-soil iterations), then commit. Then the default's plate track under
//! a spatial train's loads (lateral forces and roll moments too), driven as the orchestrator
//! drives it (windows of 6 steps, three passes over each, three trials a step with other
//! forces, as the contact's iterates are), with the rails' receptance (`receptance =
//! true`, the default: the repeated trials answered by it, vertically and laterally) and
//! without. Prints figures; asserts nothing.
//!
//! Run: `cargo bench -p track-node --bench track_step` (`TTTZ_BENCH_STEPS`, default 2000;
//! `TTTZ_BENCH_VARIANT=plate-region` runs one variant, e.g. under `perf record`).

use std::time::Instant;

use track_node::slab_track::SlabTrack;
use tttz_node::Solver;
use tttz_protocol::ports::{WHEEL_POSITION, WHEEL_RAIL_FORCE, WHEEL_RAIL_LATERAL_FORCE};
use tttz_protocol::{PortSpec, Setup};

const DT: f64 = 2.0e-4;
const SPEED: f64 = 83.333333;

fn main() {
    let steps: usize = std::env::var("TTTZ_BENCH_STEPS").ok().and_then(|v| v.parse().ok()).unwrap_or(2000);
    // The wheelsets of 3 CRH2 cars (17.5 m bogie centres, 2.5 m wheelbase, 25 m cars), the
    // leading one at x = 0.
    let mut wheelsets = Vec::new();
    for car in 0..3 {
        for bogie in [0.0, 17.5] {
            for axle in [0.0, 2.5] {
                wheelsets.push(-(car as f64 * 25.0 + 3.75 + bogie + axle - 3.75));
            }
        }
    }
    let nw = 2 * wheelsets.len();
    let base = "x_start = -92.0\nlength = 224.0\nmonitors = [14.2, 31.7]\n";
    let interfaces = "support_stiffness_per_area = 1.0e9\nsupport_damping_per_area = 0.0\n";
    // The track's setup for `steps` steps of `DT` with the section `section` under the wheel ports `upstream`.
    let setup = |section: String, upstream: Vec<PortSpec>| Setup { dt: DT, dt_r: DT, n_tm: 6, duration: steps as f64 * DT, model: "slab_track".into(), section, interfaces: interfaces.into(), upstream };
    println!("== track node alone, {steps} steps of {DT} s, {nw} wheels, 3 trials a step");
    println!("{:<14} {:>8} {:>9} {:>12} {:>12} {:>12} {:>12}", "variant", "DOFs", "supports", "factor nnz", "envelope", "µs / trial", "vs beam");
    let mut beam = None;
    for (label, elements) in [("beam", "elements = \"beam\"\n"), ("plate-region", "elements = \"plate\"\nplate_region = [0.0, 40.0]\n"), ("plate", "elements = \"plate\"\n")] {
        if std::env::var("TTTZ_BENCH_VARIANT").is_ok_and(|v| v != label) {
            continue;
        }
        let section = format!("{base}{elements}{}", std::env::var("TTTZ_BENCH_SECTION").unwrap_or_default().replace("\\n", "\n"));
        let setup = setup(section, vec![PortSpec::new(WHEEL_RAIL_FORCE, nw), PortSpec::new(WHEEL_POSITION, nw)]);
        let mut track = SlabTrack::new(&setup, false).expect("the default track");
        let (dofs, ns) = track.size();
        let factor = track.newmark().effective_factor();
        let (nnz, envelope) = (factor.factor_nonzeros(), factor.envelope_entries());
        let mut input = vec![0.0; 2 * nw + ns];
        let mut output = vec![0.0; 2 * nw + 2 * ns];
        let started = Instant::now();
        for step in 1..=steps {
            let t = step as f64 * DT;
            for (i, &x0) in wheelsets.iter().enumerate() {
                for side in 0..2 {
                    input[2 * i + side] = 7.0e4;
                    input[nw + 2 * i + side] = x0 + SPEED * t;
                }
            }
            for _ in 0..3 {
                track.trial(t, DT, &input, &mut output).expect("a trial");
            }
            track.commit().expect("commit");
        }
        let per_trial = started.elapsed().as_secs_f64() / (3 * steps) as f64 * 1e6;
        let b = *beam.get_or_insert(per_trial);
        println!("{label:<14} {dofs:>8} {ns:>9} {nnz:>12} {:>12} {per_trial:>12.1} {:>12.3}", envelope.map_or("-".into(), |e| e.to_string()), per_trial / b);
    }

    // The spatial train's loads on the default's plate track, with the receptance and without.
    println!("{:<28} {:>12} {:>12}", "spatial loads, plate-region", "µs / trial", "vs without");
    let mut without = None;
    for receptance in [false, true] {
        let section = format!("{base}elements = \"plate\"\nplate_region = [0.0, 40.0]\nreceptance = {receptance}\n");
        let setup = setup(section, vec![PortSpec::new(WHEEL_RAIL_FORCE, nw), PortSpec::new(WHEEL_POSITION, nw), PortSpec::new(WHEEL_RAIL_LATERAL_FORCE, nw)]);
        let mut track = SlabTrack::new(&setup, false).expect("the default track");
        let (_, ns) = track.size();
        let mut input = vec![0.0; 4 * nw + ns];
        let mut output = vec![0.0; 4 * nw + 2 * ns];
        // As the orchestrator drives it: windows of N_TM = 6 steps, three track-soil passes over
        // each (the track rolled back between them), three contact iterates a step.
        let started = Instant::now();
        let windows = steps / 6;
        for window in 0..windows {
            for pass in 0..3 {
                if pass > 0 {
                    track.rollback();
                }
                for j in 1..=6 {
                    let t = (window * 6 + j) as f64 * DT;
                    for k in 0..3 {
                        let f = 1.0 + 1e-3 * (k + pass) as f64;
                        for (i, &x0) in wheelsets.iter().enumerate() {
                            for side in 0..2 {
                                let w = 2 * i + side;
                                let sign = if side == 0 { 1.0 } else { -1.0 };
                                input[w] = 7.0e4 * f;
                                input[nw + w] = x0 + SPEED * t;
                                input[2 * nw + w] = sign * 5.0e3 * f;
                                input[3 * nw + w] = sign * 2.0e2 * f;
                            }
                        }
                        track.trial(t, DT, &input, &mut output).expect("a trial");
                    }
                    if j < 6 {
                        track.accept().expect("accept");
                    }
                }
            }
            track.commit().expect("commit");
        }
        let steps = windows * 6 * 3;
        let per_trial = started.elapsed().as_secs_f64() / (3 * steps) as f64 * 1e6;
        let w = *without.get_or_insert(per_trial);
        println!("{:<28} {per_trial:>12.1} {:>12.3}", format!("receptance = {receptance}"), per_trial / w);
    }
}
