//! The wheel-rail contact of the spatial train: profiles ([`profile`]), the contact geometry
//! over the wheelset's lateral shift ([`geometry`]), the Hertz contact ellipse from the
//! curvatures ([`ellipse`]), Kalker's linear creep coefficients and the saturation of the creep
//! forces ([`creep`]).

pub mod creep;
pub mod ellipse;
pub mod geometry;
pub mod profile;

use crate::hertz::Hertz;
use creep::{CreepForces, CreepLaw};
use geometry::{ContactPoint, ContactTable};

/// What a wheelset's contact forces depend on: its own motion (DOFs y, z, φ, ψ and their
/// rates) and, per rail (0 left, 1 right), the rail under its wheel: vertical position
/// (displacement and vertical irregularity, m, down), lateral position of the head
/// (displacement and alignment, m, right) and the head's lateral velocity, m/s.
#[derive(Debug, Clone, Copy, Default)]
pub struct WheelsetMotion {
    pub u: [f64; 4],
    pub v: [f64; 4],
    pub rail_z: [f64; 2],
    pub rail_y: [f64; 2],
    pub rail_vy: [f64; 2],
}

/// One wheel's contact.
#[derive(Debug, Clone, Copy, Default)]
pub struct WheelForces {
    /// Normal force, N (0: out of contact), and the contact angle, rad, with the roll.
    pub normal: f64,
    pub angle: f64,
    /// The wheel's lateral shift on its rail, m (toward its flange positive), and the
    /// approach of wheel and rail along the normal, m (positive: compressed).
    pub shift: f64,
    pub approach: f64,
    /// The creep forces in the contact's frame.
    pub creep: CreepForces,
    /// The loads on the rail: vertical (N, down), lateral (N, right) at the head, and the
    /// moment about the head's top centre line (N m, about +x: the vertical force's offset; the
    /// track adds the lateral force's lever to the rail's shear centre).
    pub rail_vertical: f64,
    pub rail_lateral: f64,
    pub rail_moment: f64,
}

/// A wheelset's contact: the generalized forces on its DOFs (y, z, φ, ψ) and each wheel's.
#[derive(Debug, Clone, Copy, Default)]
pub struct WheelsetForces {
    pub q: [f64; 4],
    pub wheels: [WheelForces; 2],
}

/// The contact model of a wheel on its rail.
#[derive(Debug, Clone)]
pub struct WheelRail {
    pub table: ContactTable,
    /// The normal law `N = (δ/G)^(3/2)` along the contact normal.
    pub hertz: Hertz,
    pub creep: CreepLaw,
    /// Per table point, Kalker's creep stiffnesses for a normal force of 1 N: `f11`, `f22` (as
    /// N^(2/3)), `f23` (as N) and `f33` (as N^(4/3)), the semi-axes growing as N^(1/3) and their
    /// ratio, hence the table's coefficients, fixed.
    creep_stiffness: Vec<[f64; 4]>,
}

impl WheelRail {
    /// `e_star`: the contact modulus of the steels, Pa.
    pub fn new(table: ContactTable, hertz: Hertz, creep: CreepLaw, e_star: f64) -> Self {
        let creep_stiffness = table
            .points
            .iter()
            .map(|p: &ContactPoint| {
                let k_rolling = 1.0 / p.radius;
                // Conformal (or concave) profiles: keep a finite ellipse across the track.
                let k_across = (p.wheel_curvature + p.rail_curvature).max(0.05 * k_rolling);
                let (a, b) = ellipse::semi_axes(k_rolling, k_across, 1.0, e_star);
                creep.stiffnesses(a, b)
            })
            .collect();
        WheelRail { table, hertz, creep, creep_stiffness }
    }

    /// Kalker's stiffnesses `[f11, f22, f23, f33]` at shift `e` of the left wheel and normal
    /// force `normal`.
    fn creep_stiffness(&self, e: f64, normal: f64) -> [f64; 4] {
        let n = self.creep_stiffness.len();
        let s = ((e - self.table.e0) / self.table.de).clamp(0.0, (n - 1) as f64);
        let i = (s.floor() as usize).min(n - 2);
        let w = s - i as f64;
        let (p, q) = (&self.creep_stiffness[i], &self.creep_stiffness[i + 1]);
        let n13 = normal.cbrt();
        let scale = [n13 * n13, n13 * n13, normal, normal * n13];
        std::array::from_fn(|k| (p[k] + (q[k] - p[k]) * w) * scale[k])
    }

    /// The contact forces of a wheelset moving at `speed`; `creep = false` leaves the creep
    /// forces out (the static equilibrium).
    pub fn wheelset(&self, m: &WheelsetMotion, speed: f64, creep: bool) -> WheelsetForces {
        let [y, z, roll, yaw] = m.u;
        let [vy, _, vroll, vyaw] = m.v;
        let r0 = self.table.placement.r0;
        let mut out = WheelsetForces::default();
        for side in 0..2 {
            // The right wheel is the mirror image: its normal's lateral part points left.
            let (s, e) = if side == 0 { (1.0, y - m.rail_y[0]) } else { (-1.0, y - m.rail_y[1]) };
            let cp = if side == 0 { self.table.left(e) } else { self.table.right(e) };
            let (b, c) = (cp.offset, cp.radius);
            let angle = cp.angle + s * roll;
            let (sn, cs) = angle.sin_cos();
            // Vertical approach of the contact point on the rail, along the normal.
            let dz = z + roll * b - m.rail_z[side] + cp.lift;
            let (normal, _) = self.hertz.force(dz * cs);
            let mut f = [0.0, normal * s * sn, -normal * cs];
            let mut spin_moment = 0.0;
            let mut forces = CreepForces::default();
            if creep && normal > 0.0 {
                let slip_x = -vyaw * b + speed * (1.0 - c / r0);
                let slip_y = vy - vroll * c - m.rail_vy[side] - speed * yaw;
                let spin = (-(speed / r0) * s * sn - vyaw * cs) / speed;
                let stiffness = self.creep_stiffness(if side == 0 { e } else { -e }, normal);
                forces = self.creep.forces_with(normal, stiffness, (slip_x / speed, slip_y / (speed * cs), spin));
                // The lateral creep force lies in the contact plane: along (cos δ, s sin δ).
                f[0] += forces.fx;
                f[1] += forces.feta * cs;
                f[2] += forces.feta * s * sn;
                spin_moment = forces.mz;
            }
            out.q[0] += f[1];
            out.q[1] += f[2];
            out.q[2] += b * f[2] - c * f[1];
            out.q[3] += -b * f[0] + spin_moment * (-cs);
            out.wheels[side] = WheelForces {
                normal,
                angle,
                shift: -s * e,
                approach: dz * cs,
                creep: forces,
                rail_vertical: -f[2],
                rail_lateral: -f[1],
                rail_moment: -cp.rail_offset * f[2],
            };
        }
        out
    }
}

/// The built-in profiles (data/; their sources in data/README.md).
const LMA: &str = include_str!("../../data/lma.csv");
const CHN60: &str = include_str!("../../data/chn60.csv");

/// `[vehicle.contact]` of the spatial train: profiles, their placement, the creep law.
#[derive(Debug, Clone, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ContactSection {
    /// `"lma"` (CRH2's wheel) or a CSV file `y_mm,z_mm` (y from the taping line toward the
    /// flange, z the radius' increase over the nominal rolling radius: the flange positive).
    pub wheel_profile: String,
    /// `"chn60"` or a CSV file `y_mm,z_mm` (y from the head's centre toward the gauge side,
    /// z the depth below the crown; upright).
    pub rail_profile: String,
    /// Rail cant toward the track centre, rad (1:40).
    pub rail_cant: f64,
    /// Gauge and the depth below the rail tops it is measured at, m.
    pub gauge: f64,
    pub gauge_depth: f64,
    /// Rail height, m (the cant turns the rail about its foot).
    pub rail_height: f64,
    /// Each wheel's taping line from the track centre, m (half the 1,353 mm back-to-back
    /// distance plus 70 mm: the 1,493 mm rolling-circle span of CRH wheelsets).
    pub taping_line: f64,
    /// The table's range of lateral shifts (±, m) and its step, m.
    pub lateral_range: f64,
    pub lateral_step: f64,
    /// Coefficient of friction; the saturation law.
    pub friction: f64,
    pub saturation: creep::Saturation,
    /// Steel: Young's modulus, Pa, and Poisson's ratio.
    pub youngs_modulus: f64,
    pub poisson: f64,
}

impl Default for ContactSection {
    fn default() -> Self {
        ContactSection {
            wheel_profile: "lma".into(),
            rail_profile: "chn60".into(),
            rail_cant: (1.0f64 / 40.0).atan(),
            gauge: 1.435,
            gauge_depth: 0.016,
            rail_height: 0.176,
            taping_line: 0.7465,
            lateral_range: 0.015,
            lateral_step: 5.0e-5,
            friction: 0.3,
            saturation: creep::Saturation::ShenHedrickElkins,
            youngs_modulus: 2.059e11,
            poisson: 0.28,
        }
    }
}

impl ContactSection {
    pub fn validate(&self, prefix: &str) -> Result<(), tttz_node::SolverError> {
        use tttz_node::section;
        for (name, v) in [("gauge", self.gauge), ("gauge_depth", self.gauge_depth), ("rail_height", self.rail_height), ("taping_line", self.taping_line), ("lateral_range", self.lateral_range), ("lateral_step", self.lateral_step), ("friction", self.friction), ("youngs_modulus", self.youngs_modulus)] {
            section::positive(format!("{prefix}.{name}"), v)?;
        }
        section::finite(format!("{prefix}.rail_cant"), self.rail_cant)?;
        if !(self.poisson > 0.0 && self.poisson < 0.5) {
            return Err(tttz_node::SolverError::config(format!("{prefix}.poisson"), "must lie in (0, 0.5)"));
        }
        if self.lateral_step > self.lateral_range / 10.0 {
            return Err(tttz_node::SolverError::config(format!("{prefix}.lateral_step"), "must be at most a tenth of lateral_range"));
        }
        Ok(())
    }

    fn profile(name: &str, builtin: (&str, &str), field: &str) -> Result<profile::Profile, tttz_node::SolverError> {
        if name == builtin.0 {
            let points = profile::Profile::parse_csv(builtin.1).expect("the built-in profiles parse");
            profile::Profile::from_points(&points, field)
        } else {
            profile::Profile::from_csv(name, field)
        }
    }

    /// The contact model for wheels of nominal rolling radius `r0` with the normal law `hertz`.
    pub fn build(&self, r0: f64, hertz: Hertz) -> Result<WheelRail, tttz_node::SolverError> {
        let wheel = Self::profile(&self.wheel_profile, ("lma", LMA), "vehicle.contact.wheel_profile")?;
        let rail = Self::profile(&self.rail_profile, ("chn60", CHN60), "vehicle.contact.rail_profile")?;
        let placement = geometry::Placement { r0, gauge: self.gauge, gauge_depth: self.gauge_depth, cant: self.rail_cant, rail_height: self.rail_height, taping_line: self.taping_line };
        // Name the profiles: the geometry's errors come from the pair, not from one field.
        let table = ContactTable::new(&wheel, &rail, placement, self.lateral_range, self.lateral_step).map_err(|e| match e {
            tttz_node::SolverError::Config { field, reason } => tttz_node::SolverError::Config { field, reason: format!("{reason} (wheel_profile {:?}, rail_profile {:?})", self.wheel_profile, self.rail_profile) },
            other => other,
        })?;
        let shear_modulus = self.youngs_modulus / (2.0 * (1.0 + self.poisson));
        let creep = CreepLaw { table: creep::KalkerTable::standard(), shear_modulus, poisson: self.poisson, friction: self.friction, saturation: self.saturation };
        let e_star = self.youngs_modulus / (2.0 * (1.0 - self.poisson * self.poisson));
        Ok(WheelRail::new(table, hertz, creep, e_star))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The built-in LMA wheel on CHN60 rails at 1:40: the contact geometry over the wheelset's
    /// shift, and its equivalent conicity.
    #[test]
    fn lma_on_chn60_at_1_in_40() {
        let c = ContactSection::default();
        let contact = c.build(0.46, Hertz::new("conical", None, 0.46).unwrap()).unwrap();
        let t = &contact.table;
        for e in [-0.012, -0.010, -0.008, -0.006, -0.004, -0.002, 0.0, 0.002, 0.004, 0.006, 0.008, 0.010] {
            let p = t.left(e);
            println!("e {:6.1} mm: angle {:6.2} deg, radius {:.5} m, lift {:7.4} mm, offset {:.4} m, rail offset {:6.2} mm, curvatures {:6.1} {:6.1} 1/m", e * 1e3, p.angle.to_degrees(), p.radius, p.lift * 1e3, p.offset, p.rail_offset * 1e3, p.wheel_curvature, p.rail_curvature);
        }
        for a in [0.001, 0.002, 0.003, 0.004, 0.006] {
            println!("equivalent conicity at {:.0} mm: {:.4}", a * 1e3, t.equivalent_conicity(a));
        }
        // Published: a nominal 0.04 for LMA on 60 kg/m rail (Zhang, Chi et al., J. Mech. Eng. 61
        // (2025) 180, abstract); with the gauge's tolerance of ±2 mm the same pair gives 0.024 to
        // 0.050 at 3 mm (UIC 519's harmonic definition): the band asserted here.
        let lambda = t.equivalent_conicity(0.003);
        assert!((0.024..=0.050).contains(&lambda), "equivalent conicity at 3 mm: {lambda}");
    }
}
