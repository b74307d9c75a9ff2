//! Issue 16: the spatial train through the process graph.

use tttz_tests::*;

/// The built-in `track-winkler` scenario with the leading wheelset just before point A, for
/// `duration` s, the vehicle model `model` and the irregularity table `irregularity`.
fn train_on_winkler(model: &str, duration: f64, irregularity: &str) -> String {
    include_str!("../../orchestrator/scenarios/track-winkler.toml")
        .replace("duration = 0.1", &format!("duration = {duration}"))
        .replace("first_wheelset_x = -5.0 ", "first_wheelset_x = 12.0 ")
        .replace("x_start = -90.0 ", "x_start = -70.0 ")
        .replace("length = 150.0", "length = 110.0")
        .replace("model = \"crh2\"", &format!("model = \"{model}\""))
        .replace("irregularity = { kind = \"spectrum\", seed = 1, min_wavelength = 1.0, max_wavelength = 100.0 }", &format!("irregularity = {irregularity}"))
}

/// The same vertical profile under both rails (no cross level), no alignment or gauge: three
/// harmonics of 0.3 mm at wavelengths 3.1, 7.7 and 19 m, on a 5 cm grid.
fn symmetric_profile() -> String {
    let mut text = String::from("x_m,left_m,right_m\n");
    for i in 0..=5000 {
        let x = -80.0 + 0.05 * i as f64;
        let z: f64 = [(3.1, 0.0), (7.7, 1.0), (19.0, 2.0)].iter().map(|(l, p)| 0.3e-3 * (std::f64::consts::TAU * x / l + p).sin()).sum();
        text.push_str(&format!("{x},{z},{z}\n"));
    }
    text
}

/// With centred wheelsets, no lateral irregularity and the same vertical profile under both
/// rails, the spatial train's vertical wheel-rail forces and rail deflections equal the
/// vertical model's within 0.5%: the lateral and roll motions stay at rest by symmetry, and
/// what differs is second order (the normal force along the contact angle of about 1/40 plus
/// the tread's slope, the rails' lateral spreading under it).
#[test]
fn issue16_centred_spatial_train_equals_the_vertical_model() {
    let s = Scratch::new("spatial-vertical");
    let profile = s.write("profile.csv", &symmetric_profile());
    let irregularity = format!("{{ kind = \"csv\", path = \"{}\" }}", profile.display());
    let mut runs = Vec::new();
    for model in ["crh2", "crh2_vertical"] {
        let out = s.dir.join(model);
        let f = run(&s.write(&format!("{model}.toml"), &train_on_winkler(model, 0.06, &irregularity)), &out);
        assert_eq!(f.code, Some(0), "{model}: {}", f.stderr);
        assert_clean(&f);
        let vehicle = Records::read(&out, "vehicle");
        let track = Records::read(&out, "track");
        let lateral = vehicle.matching(|n| n.ends_with("_lateral_displacement_m"));
        runs.push((vehicle.wheel_forces(), track.matching(|n| n.starts_with("rail_left_w")), lateral));
    }
    let ((fs, rs, lateral), (fv, rv, _)) = (&runs[0], &runs[1]);
    assert_eq!(fs.len(), fv.len(), "wheel count");
    let peak = |c: &[Vec<f64>]| c.iter().flat_map(|x| x.iter()).fold(0.0f64, |m, x| m.max(x.abs()));
    let largest_difference = |a: &[Vec<f64>], b: &[Vec<f64>]| a.iter().zip(b).flat_map(|(x, y)| x.iter().zip(y)).map(|(x, y)| (x - y).abs()).fold(0.0, f64::max);
    let force = largest_difference(fs, fv) / peak(fv);
    let rail = largest_difference(rs, rv) / peak(rv);
    let dynamic = fv.iter().flat_map(|c| c.iter()).fold(0.0f64, |m, x| m.max(*x)) / fv.iter().flat_map(|c| c.iter()).fold(f64::MAX, |m, x| m.min(*x));
    println!(
        "vertical wheel forces differ by {:.3}% of the peak {:.1} kN (largest/smallest force {dynamic:.3}); rail deflections at A and B by {:.3}% of {:.3} mm; largest wheelset lateral shift {:.2e} m",
        force * 100.0,
        peak(fv) / 1e3,
        rail * 100.0,
        peak(rv) * 1e3,
        peak(lateral)
    );
    assert!(force < 5e-3, "wheel forces differ by {:.3}%", force * 100.0);
    assert!(rail < 5e-3, "rail deflections differ by {:.3}%", rail * 100.0);
    assert!(peak(lateral) < 1e-6, "the wheelsets should stay centred: {:e} m", peak(lateral));
}

/// A wheel or rail profile file that is missing, not monotonic, or gives no contact at the
/// wheel's position ends `check` and `run` with exit status 2 and a message naming the file
/// and the field, before any node is set up.
#[test]
fn issue16_bad_profiles_are_refused_naming_file_and_field() {
    let s = Scratch::new("bad-profiles");
    let quick = include_str!("../../orchestrator/scenarios/quick.toml");
    let points = |ys: &[f64]| ys.iter().map(|y| format!("{y},0.0\n")).collect::<String>();
    let non_monotonic = s.write("non-monotonic.csv", &format!("y_mm,z_mm\n{}", points(&[0.0, 5.0, 3.0, 10.0, 12.0, 15.0])));
    // A "wheel" 50 to 70 mm inside the taping line: it never reaches the rail head.
    let beside = s.write("beside.csv", &format!("y_mm,z_mm\n{}", points(&(0..40).map(|i| -120.0 + 0.5 * i as f64).collect::<Vec<_>>())));
    let missing = s.dir.join("missing.csv");
    let cases = [
        ("wheel_profile", missing.clone(), "vehicle.contact.wheel_profile", "missing.csv"),
        ("rail_profile", missing, "vehicle.contact.rail_profile", "missing.csv"),
        ("wheel_profile", non_monotonic, "vehicle.contact.wheel_profile", "non-monotonic.csv"),
        ("wheel_profile", beside, "vehicle.contact", "beside.csv"),
    ];
    for (i, (key, path, field, file)) in cases.iter().enumerate() {
        let text = quick.replacen("[track]\n", &format!("[vehicle.contact]\n{key} = \"{}\"\n\n[track]\n", path.display()), 1);
        let scenario = s.write(&format!("case{i}.toml"), &text);
        let out = s.dir.join(format!("out{i}"));
        for args in [vec!["check".as_ref(), scenario.as_os_str()], vec!["run".as_ref(), scenario.as_os_str(), "--out".as_ref(), out.as_os_str()]] {
            let f = start_with(&args, &[]).finish(std::time::Duration::from_secs(60));
            let message = f.stderr.lines().filter(|l| l.starts_with("orchestrator:")).collect::<Vec<_>>().join(" | ");
            println!("{key} = {file}: {message}");
            assert_eq!(f.code, Some(2), "{key} = {file}: {}", f.stderr);
            assert!(message.contains(field) && message.contains(file), "{key} = {file}: the message should name {field} and {file}: {message}");
            assert!(!f.stderr.contains("node set up"), "a node was set up:\n{}", f.stderr);
        }
        assert!(!out.exists(), "run wrote {}", out.display());
    }
}
