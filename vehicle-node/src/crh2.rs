//! CRH2 cars in the vertical plane: car body and two bogies with bounce, pitch and roll, four
//! wheelsets with bounce and roll (17 DOFs per car), primary and secondary suspensions as
//! spring-dashpots (Zhai, *Vehicle-Track Coupled Dynamics*, 2020, ch. 2), nonlinear Hertzian
//! wheel-rail contact with loss of contact, and the rail irregularity of each rail under each
//! wheel as excitation.
//!
//! Sign conventions: z positive downward; a point at longitudinal offset s (positive in the
//! direction of travel) and lateral offset y (positive to the right) on a body moves
//! `z + s β + y φ`.

use nalgebra::{DMatrix, DVector};
use serde::{Deserialize, Serialize};
use tttz_node::{section, SolverError};
use tttz_numerics::newmark::{NewmarkCoefficients, NewmarkParameters};
use tttz_protocol::Role;

use crate::hertz::Hertz;
use crate::irregularity::IrregularitySection;

/// One car type: Tables A.1 (motor car) and A.2 (trailer) of the paper, every row, and what the
/// spatial car needs that the tables do not give (lateral and anti-yaw dampers, heights; their
/// sources at each field and in README.md). Stiffness and damping per axle box (primary) and
/// per bogie side (secondary), the convention of Zhai (2020) for CRH2 data, which the paper's
/// tables do not state. Inertias about the car's axes: X along the track (roll), Y lateral
/// (pitch; the wheelset's spin), Z vertical (yaw).
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CarParameters {
    /// kg.
    pub body_mass: f64,
    /// kg m², about the lateral axis (pitch), the longitudinal axis (roll), the vertical axis (yaw).
    pub body_pitch_inertia: f64,
    pub body_roll_inertia: f64,
    pub body_yaw_inertia: f64,
    pub bogie_mass: f64,
    pub bogie_pitch_inertia: f64,
    pub bogie_roll_inertia: f64,
    pub bogie_yaw_inertia: f64,
    pub wheelset_mass: f64,
    pub wheelset_roll_inertia: f64,
    pub wheelset_yaw_inertia: f64,
    /// About the axle (Y): the spin's gyroscopic coupling of roll and yaw.
    pub wheelset_spin_inertia: f64,
    /// Vertical (Z) stiffness and damping per axle box, N/m and N s/m.
    pub primary_stiffness: f64,
    pub primary_damping: f64,
    /// Longitudinal (X) and lateral (Y) stiffness and damping per axle box (the tables give the
    /// stiffness; the damping is not given: none longitudinally and 10 kN s/m laterally, as in
    /// the CRH-type data of Xia et al. 2019, Table 2: README "Assumed parameters").
    pub primary_stiffness_x: f64,
    pub primary_stiffness_y: f64,
    pub primary_damping_x: f64,
    pub primary_damping_y: f64,
    /// Vertical (Z) stiffness and damping per bogie side (air spring).
    pub secondary_stiffness: f64,
    pub secondary_damping: f64,
    /// Longitudinal (X) and lateral (Y) stiffness per bogie side, the lateral damping per bogie
    /// side (the table's secondary Y damping: the lateral damper).
    pub secondary_stiffness_x: f64,
    pub secondary_stiffness_y: f64,
    pub secondary_damping_y: f64,
    /// Anti-yaw damper per bogie side, N s/m, and its lateral half spacing, m (not in the
    /// tables; README "Assumed parameters").
    pub anti_yaw_damping: f64,
    pub anti_yaw_half_spacing: f64,
    /// Heights, m (not in the tables): the car body's centre of gravity above the secondary
    /// suspension, the secondary suspension above the bogie frame's centre of gravity, the bogie
    /// frame's centre of gravity above the axles (the primary suspension acts at axle height).
    pub body_cg_above_secondary: f64,
    pub secondary_above_bogie_cg: f64,
    pub bogie_cg_above_axle: f64,
    /// Half distance between bogie centres, m.
    pub half_bogie_spacing: f64,
    /// Half wheelbase of a bogie, m.
    pub half_wheelbase: f64,
    /// Wheel radius, m.
    pub wheel_radius: f64,
}

impl CarParameters {
    /// Table A.1 (and the assumptions for what it does not give).
    pub fn motor() -> Self {
        CarParameters {
            body_mass: 48000.0,
            body_pitch_inertia: 2.7e6,
            body_roll_inertia: 1.15e5,
            body_yaw_inertia: 2.7e6,
            bogie_mass: 3200.0,
            bogie_pitch_inertia: 7200.0,
            bogie_roll_inertia: 3200.0,
            bogie_yaw_inertia: 6800.0,
            wheelset_mass: 2400.0,
            wheelset_roll_inertia: 1200.0,
            wheelset_yaw_inertia: 1200.0,
            wheelset_spin_inertia: 200.0,
            primary_stiffness: 1.04e6,
            primary_damping: 3.0e4,
            primary_stiffness_x: 9.0e6,
            primary_stiffness_y: 3.0e6,
            primary_damping_x: 0.0,
            primary_damping_y: PRIMARY_LATERAL_DAMPING,
            secondary_stiffness: 0.4e6,
            secondary_damping: 4.0e4,
            secondary_stiffness_x: 0.24e6,
            secondary_stiffness_y: 0.24e6,
            secondary_damping_y: 3.0e4,
            anti_yaw_damping: ANTI_YAW_DAMPING,
            anti_yaw_half_spacing: ANTI_YAW_HALF_SPACING,
            body_cg_above_secondary: BODY_CG_ABOVE_SECONDARY,
            secondary_above_bogie_cg: SECONDARY_ABOVE_BOGIE_CG,
            bogie_cg_above_axle: BOGIE_CG_ABOVE_AXLE,
            half_bogie_spacing: 8.6875,
            half_wheelbase: 1.25,
            wheel_radius: 0.46,
        }
    }

    /// Table A.2.
    pub fn trailer() -> Self {
        CarParameters {
            body_mass: 44000.0,
            body_roll_inertia: 1.0e5,
            bogie_mass: 2400.0,
            bogie_pitch_inertia: 2200.0,
            bogie_roll_inertia: 1800.0,
            bogie_yaw_inertia: 2800.0,
            wheelset_roll_inertia: 1100.0,
            wheelset_yaw_inertia: 1100.0,
            primary_stiffness: 0.7e6,
            primary_damping: 4.0e4,
            primary_stiffness_y: 5.0e6,
            secondary_stiffness: 0.3e6,
            secondary_damping: 4.5e4,
            secondary_stiffness_x: 0.28e6,
            secondary_stiffness_y: 0.28e6,
            secondary_damping_y: 2.5e4,
            ..CarParameters::motor()
        }
    }

    /// Total mass, kg.
    pub fn mass(&self) -> f64 {
        self.body_mass + 2.0 * self.bogie_mass + 4.0 * self.wheelset_mass
    }
}

/// What Tables A.1 and A.2 do not give, from the parameter table of a Chinese high-speed
/// (CRH-type) vehicle whose geometry matches the paper's (primary and secondary half spacings
/// 1.0 and 1.23 m, contact half spacing 0.7465 m): "Numerical investigation into the critical
/// speed and frequency of the hunting motion in railway vehicle system", Mathematical
/// Problems in Engineering 2019, art. 7163732, Table 2 (README "Assumed parameters"):
/// the anti-yaw damper per bogie side (its first stage, linear; the series stiffness of
/// 10 MN/m left out) at 1.35 m, the primary lateral damping per axle box, and the heights.
pub const ANTI_YAW_DAMPING: f64 = 3.0e5;
pub const ANTI_YAW_HALF_SPACING: f64 = 1.35;
pub const PRIMARY_LATERAL_DAMPING: f64 = 1.0e4;
pub const BODY_CG_ABOVE_SECONDARY: f64 = 0.852;
pub const SECONDARY_ABOVE_BOGIE_CG: f64 = 0.162;
pub const BOGIE_CG_ABOVE_AXLE: f64 = 0.148;

/// `[vehicle]` with `model = "crh2"`.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Crh2Section {
    pub model: Option<String>,
    /// m/s (default 300 km/h).
    pub speed: f64,
    /// Car types from the front; "motor" or "trailer" (default: the paper's 1 motor car + 2
    /// trailers).
    pub consist: Vec<String>,
    /// x of the leading wheelset at t = 0, m.
    pub first_wheelset_x: f64,
    /// Distance between corresponding points of neighbouring cars, m (CRH2 intermediate car,
    /// 25.0 m).
    pub car_length: f64,
    /// Lateral half spacing of primary springs, secondary springs and wheel-rail contact
    /// points, m (Zhai 2020, CRH-type bogies: 1.0, 1.23, 0.7475).
    pub primary_half_spacing: f64,
    pub secondary_half_spacing: f64,
    pub contact_half_spacing: f64,
    pub gravity: f64,
    /// Hertz constant: "conical" or "worn" tread (Zhai's formulas), or a value in m/N^(2/3).
    pub tread: String,
    pub hertz_constant: Option<f64>,
    pub motor: CarParameters,
    pub trailer: CarParameters,
    pub irregularity: IrregularitySection,
    /// Wheel-rail contact of the spatial car (`model = "crh2"`): profiles, placement, creep.
    pub contact: crate::wheel_rail::ContactSection,
    /// A further rail profile added to `irregularity`: the rail deformation the settled soil
    /// causes (written by the jump-step study before each passage, paper section 4.1 Step 5).
    /// A CSV file with columns `x_m`, `left_m`, `right_m` (positive downward), or none.
    pub settlement_irregularity: Option<String>,
    pub newmark: NewmarkParameters,
    /// A wheel-rail force above this multiple of the wheel's static load ends the run as
    /// diverged (measured high-speed dynamic factors stay below about 3, Zhai 2020 ch. 9; a
    /// diverging partitioned scheme passes 10 within a few steps).
    pub divergence_force_ratio: f64,
}

impl Default for Crh2Section {
    fn default() -> Self {
        Crh2Section {
            model: None,
            speed: 300.0 / 3.6,
            consist: vec!["motor".into(), "trailer".into(), "trailer".into()],
            first_wheelset_x: -20.0,
            car_length: 25.0,
            primary_half_spacing: 1.0,
            secondary_half_spacing: 1.23,
            contact_half_spacing: 0.7475,
            gravity: 9.81,
            tread: "conical".into(),
            hertz_constant: None,
            motor: CarParameters::motor(),
            trailer: CarParameters::trailer(),
            divergence_force_ratio: 10.0,
            irregularity: IrregularitySection::default(),
            contact: crate::wheel_rail::ContactSection::default(),
            settlement_irregularity: None,
            newmark: NewmarkParameters::default(),
        }
    }
}

impl CarParameters {
    /// Every inertia, stiffness and length positive, damping >= 0; the bogies and wheelsets
    /// must fit the car.
    pub fn validate(&self, prefix: &str) -> Result<(), SolverError> {
        let f = |name: &str| format!("{prefix}.{name}");
        for (name, v) in [
            ("body_mass", self.body_mass),
            ("body_pitch_inertia", self.body_pitch_inertia),
            ("body_roll_inertia", self.body_roll_inertia),
            ("bogie_mass", self.bogie_mass),
            ("bogie_pitch_inertia", self.bogie_pitch_inertia),
            ("bogie_roll_inertia", self.bogie_roll_inertia),
            ("wheelset_mass", self.wheelset_mass),
            ("wheelset_roll_inertia", self.wheelset_roll_inertia),
            ("primary_stiffness", self.primary_stiffness),
            ("secondary_stiffness", self.secondary_stiffness),
            ("half_bogie_spacing", self.half_bogie_spacing),
            ("half_wheelbase", self.half_wheelbase),
            ("wheel_radius", self.wheel_radius),
        ] {
            section::positive(f(name), v)?;
        }
        for (name, v) in [
            ("body_yaw_inertia", self.body_yaw_inertia),
            ("bogie_yaw_inertia", self.bogie_yaw_inertia),
            ("wheelset_yaw_inertia", self.wheelset_yaw_inertia),
            ("wheelset_spin_inertia", self.wheelset_spin_inertia),
            ("primary_stiffness_x", self.primary_stiffness_x),
            ("primary_stiffness_y", self.primary_stiffness_y),
            ("secondary_stiffness_x", self.secondary_stiffness_x),
            ("secondary_stiffness_y", self.secondary_stiffness_y),
            ("anti_yaw_half_spacing", self.anti_yaw_half_spacing),
        ] {
            section::positive(f(name), v)?;
        }
        for (name, v) in [
            ("primary_damping", self.primary_damping),
            ("secondary_damping", self.secondary_damping),
            ("primary_damping_x", self.primary_damping_x),
            ("primary_damping_y", self.primary_damping_y),
            ("secondary_damping_y", self.secondary_damping_y),
            ("anti_yaw_damping", self.anti_yaw_damping),
            ("body_cg_above_secondary", self.body_cg_above_secondary),
            ("secondary_above_bogie_cg", self.secondary_above_bogie_cg),
            ("bogie_cg_above_axle", self.bogie_cg_above_axle),
        ] {
            section::non_negative(f(name), v)?;
        }
        if self.half_wheelbase >= self.half_bogie_spacing {
            return Err(SolverError::config(f("half_wheelbase"), format!("{} m: the two bogies of a car would overlap (half_bogie_spacing {} m)", self.half_wheelbase, self.half_bogie_spacing)));
        }
        Ok(())
    }
}

impl Crh2Section {
    /// Parse and check `[vehicle]`; every error names its field.
    pub fn parse(text: &str) -> Result<Self, SolverError> {
        // A car type given in part keeps its table's values for the rest.
        let defaults = [("motor".to_string(), section::as_table(&CarParameters::motor())), ("trailer".to_string(), section::as_table(&CarParameters::trailer()))];
        let text = section::fill_named_tables(Role::Vehicle.as_str(), text, "", &defaults)?;
        let s: Crh2Section = section::parse(Role::Vehicle.as_str(), &text)?;
        s.validate()?;
        Ok(s)
    }

    fn validate(&self) -> Result<(), SolverError> {
        if self.consist.is_empty() {
            return Err(SolverError::config("vehicle.consist", "needs at least one car"));
        }
        for (i, c) in self.consist.iter().enumerate() {
            if c != "motor" && c != "trailer" {
                return Err(SolverError::config(format!("vehicle.consist[{i}]"), format!("unknown car type {c:?}: motor or trailer")));
            }
        }
        section::count("vehicle.consist", self.consist.len(), MAX_CARS)?;
        section::positive("vehicle.speed", self.speed)?;
        section::finite("vehicle.first_wheelset_x", self.first_wheelset_x)?;
        section::positive("vehicle.car_length", self.car_length)?;
        section::positive("vehicle.primary_half_spacing", self.primary_half_spacing)?;
        section::positive("vehicle.secondary_half_spacing", self.secondary_half_spacing)?;
        section::positive("vehicle.contact_half_spacing", self.contact_half_spacing)?;
        section::non_negative("vehicle.gravity", self.gravity)?;
        if !(self.divergence_force_ratio > 1.0 && self.divergence_force_ratio.is_finite()) {
            return Err(SolverError::config("vehicle.divergence_force_ratio", "must be a finite number greater than 1"));
        }
        for (name, car) in [("motor", &self.motor), ("trailer", &self.trailer)] {
            car.validate(&format!("vehicle.{name}"))?;
            let length = 2.0 * (car.half_bogie_spacing + car.half_wheelbase);
            if self.consist.len() > 1 && self.consist.iter().any(|c| c == name) && length > self.car_length {
                return Err(SolverError::config("vehicle.car_length", format!("{} m is shorter than the {name} car's wheelbase span of {length} m: neighbouring cars would overlap", self.car_length)));
            }
        }
        // The Hertz constant from the tread (or the given one), for every wheel radius.
        for car in [&self.motor, &self.trailer] {
            Hertz::new(&self.tread, self.hertz_constant, car.wheel_radius)?;
        }
        self.irregularity.validate("vehicle.irregularity")?;
        self.contact.validate("vehicle.contact")?;
        self.newmark.validate().map_err(|r| SolverError::config("vehicle.newmark", r))
    }

    pub fn car(&self, i: usize) -> &CarParameters {
        if self.consist[i] == "motor" { &self.motor } else { &self.trailer }
    }
}

/// DOFs of one car.
pub const CAR_DOFS: usize = 17;

/// Most cars in a consist (a 16-car CRH2 unit coupled to a second: 32; the model's dense
/// matrices grow with the square of the count).
pub const MAX_CARS: usize = 64;

/// x of the leading and of the last wheelset at t = 0, m.
pub fn wheel_span(s: &Crh2Section) -> (f64, f64) {
    let n = s.consist.len();
    let last = s.car(n - 1);
    (s.first_wheelset_x, s.first_wheelset_x - (n - 1) as f64 * s.car_length - 2.0 * (last.half_bogie_spacing + last.half_wheelbase))
}

/// One wheel-rail contact: which wheelset DOFs carry it and where it is at t = 0.
#[derive(Debug, Clone)]
pub struct Wheel {
    /// `(dof, weight)`: the contact point's vertical displacement is `Σ weight u[dof]`.
    pub weights: [(usize, f64); 2],
    /// 0 left rail, 1 right rail.
    pub rail: usize,
    pub x0: f64,
    pub hertz: Hertz,
}

/// The linear part of the train: matrices, gravity load, wheels.
pub struct TrainModel {
    pub m: DMatrix<f64>,
    pub c: DMatrix<f64>,
    pub k: DMatrix<f64>,
    pub gravity: DVector<f64>,
    pub wheels: Vec<Wheel>,
    pub coefficients: NewmarkCoefficients,
}

fn link(a: &mut DMatrix<f64>, p: &[(usize, f64)], q: &[(usize, f64)], value: f64) {
    let both: Vec<(usize, f64)> = p.iter().copied().chain(q.iter().map(|&(i, w)| (i, -w))).collect();
    for &(i, wi) in &both {
        for &(j, wj) in &both {
            a[(i, j)] += value * wi * wj;
        }
    }
}

impl TrainModel {
    pub fn new(s: &Crh2Section, dt: f64) -> Result<Self, SolverError> {
        let n = CAR_DOFS * s.consist.len();
        let (mut m, mut c, mut k) = (DMatrix::zeros(n, n), DMatrix::zeros(n, n), DMatrix::zeros(n, n));
        let mut gravity = DVector::zeros(n);
        let mut wheels = Vec::new();
        for (ci, _) in s.consist.iter().enumerate() {
            let p = s.car(ci);
            let o = ci * CAR_DOFS;
            let body = |sx: f64, y: f64| vec![(o, 1.0), (o + 1, sx), (o + 2, y)];
            let bogie = |b: usize, sx: f64, y: f64| vec![(o + 3 + 3 * b, 1.0), (o + 4 + 3 * b, sx), (o + 5 + 3 * b, y)];
            let wheelset = |w: usize, y: f64| vec![(o + 9 + 2 * w, 1.0), (o + 10 + 2 * w, y)];
            for (d, v) in [(0, p.body_mass), (1, p.body_pitch_inertia), (2, p.body_roll_inertia)] {
                m[(o + d, o + d)] = v;
            }
            gravity[o] = p.body_mass * s.gravity;
            for b in 0..2 {
                let d = o + 3 + 3 * b;
                m[(d, d)] = p.bogie_mass;
                m[(d + 1, d + 1)] = p.bogie_pitch_inertia;
                m[(d + 2, d + 2)] = p.bogie_roll_inertia;
                gravity[d] = p.bogie_mass * s.gravity;
                let sb = if b == 0 { p.half_bogie_spacing } else { -p.half_bogie_spacing };
                for y in [-s.secondary_half_spacing, s.secondary_half_spacing] {
                    link(&mut k, &body(sb, y), &bogie(b, 0.0, y), p.secondary_stiffness);
                    link(&mut c, &body(sb, y), &bogie(b, 0.0, y), p.secondary_damping);
                }
                for j in 0..2 {
                    let w = 2 * b + j;
                    let sw = if j == 0 { p.half_wheelbase } else { -p.half_wheelbase };
                    let d = o + 9 + 2 * w;
                    m[(d, d)] = p.wheelset_mass;
                    m[(d + 1, d + 1)] = p.wheelset_roll_inertia;
                    gravity[d] = p.wheelset_mass * s.gravity;
                    for y in [-s.primary_half_spacing, s.primary_half_spacing] {
                        link(&mut k, &bogie(b, sw, y), &wheelset(w, y), p.primary_stiffness);
                        link(&mut c, &bogie(b, sw, y), &wheelset(w, y), p.primary_damping);
                    }
                    let x0 = s.first_wheelset_x - ci as f64 * s.car_length - p.half_bogie_spacing + sb - p.half_wheelbase + sw;
                    let hertz = Hertz::new(&s.tread, s.hertz_constant, p.wheel_radius)?;
                    for (rail, y) in [(0, -s.contact_half_spacing), (1, s.contact_half_spacing)] {
                        wheels.push(Wheel { weights: [(d, 1.0), (d + 1, y)], rail, x0, hertz });
                    }
                }
            }
        }
        Ok(TrainModel { m, c, k, gravity, wheels, coefficients: NewmarkCoefficients::new(s.newmark, dt) })
    }
}
