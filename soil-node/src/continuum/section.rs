//! The `[soil]` section of `model = "continuum"`: zones and their materials, damping,
//! boundaries, solver options; parsed and checked here before anything is built (`Check` and
//! `Setup` alike).

use serde::{Deserialize, Serialize};
use tttz_node::{section, SolverError};
use tttz_numerics::newmark::NewmarkParameters;
use tttz_numerics::sparse::Precision;
use tttz_protocol::Role;

use super::mesh::{Geometry, Zone};
use crate::winkler::{K30_SUBGRADE, SUBGRADE_IMPEDANCE};

/// One zone's elastic properties.
#[derive(Debug, Clone, Copy, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Material {
    /// Pa.
    pub youngs_modulus: f64,
    pub poisson: f64,
    /// kg/m³.
    pub density: f64,
}

/// Zone properties: Table A.4 for surface layer, bed bottom, body and gravel. The paper gives
/// no subsoil properties: 30 MPa, 0.35, 1800 kg/m³, a soft natural ground (consistent with the
/// subsoil carrying most of the settlement, paper section 5.1). Abutment: C30 concrete.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Materials {
    pub surface: Material,
    pub bed_bottom: Material,
    pub body: Material,
    pub gravel: Material,
    pub subsoil: Material,
    pub abutment: Material,
}

impl Default for Materials {
    fn default() -> Self {
        let m = |e: f64, nu: f64, rho: f64| Material { youngs_modulus: e, poisson: nu, density: rho };
        Materials {
            surface: m(180e6, 0.27, 2000.0),
            bed_bottom: m(110e6, 0.3, 1800.0),
            body: m(60e6, 0.35, 1700.0),
            gravel: m(500e6, 0.15, 1500.0),
            subsoil: m(30e6, 0.35, 1800.0),
            abutment: m(30e9, 0.2, 2500.0),
        }
    }
}

impl Materials {
    pub fn of(&self, z: Zone) -> Material {
        match z {
            Zone::Surface => self.surface,
            Zone::BedBottom => self.bed_bottom,
            Zone::Body => self.body,
            Zone::Gravel => self.gravel,
            Zone::Subsoil => self.subsoil,
            Zone::Abutment => self.abutment,
        }
    }
}

/// `[soil]` with `model = "continuum"`.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ContinuumSection {
    pub model: Option<String>,
    pub geometry: Geometry,
    pub materials: Materials,
    /// Rayleigh damping `C = alpha M + beta K`: 2% of critical at 5 and 50 Hz (the paper gives
    /// none; 2-5% is the usual small-strain damping of compacted subgrade).
    pub rayleigh_alpha: f64,
    pub rayleigh_beta: f64,
    /// Viscous-spring boundary (Liu Jingbo et al. 2006): springs `alpha G / R` per area normal
    /// and tangential, dashpots `rho c_p` and `rho c_s`; R the distance from the track.
    pub boundary_alpha_normal: f64,
    pub boundary_alpha_tangential: f64,
    /// x positions whose surface displacement under the track centre is recorded, m.
    pub monitors: Vec<f64>,
    pub newmark: NewmarkParameters,
    /// Fill-reducing ordering of the factorised matrices: approximate minimum degree (faer's
    /// default), geometric nested dissection, or along the track (the nodes by x: a band one
    /// cross-section wide). On the 44,000-DOF mesh of the `soil_step` bench minimum degree
    /// and nested dissection give 29.9e6 and 31.8e6 factor nonzeros; on the paper-size mesh
    /// (750,000 DOFs, 0.2 m along x) 2.77e9, 2.58e9 and, along the track, 2.13e9 (faer's
    /// symbolic factorisation, measured): once the mesh is much longer than its section is
    /// wide, the band is the smallest.
    pub ordering: Ordering,
    /// The ground under support points beyond the mesh's ends (the track is usually longer
    /// than the soil model, so that the train starts and ends on it).
    pub outside: OutsideGround,
    /// Condense the soil onto the support points once per study (see [`super::condensation`]): a
    /// coupling iteration then costs a dense product, not a solve. `true` (`"full"`): the
    /// interface response and the columns `Z_E` (4 n m bytes in f32, n DOFs, m interface
    /// nodes), one solve per step and speculative steps; `"response"`: the interface response
    /// alone (m x m), two solves per step (the step's interface at rest and the accepted state),
    /// for meshes whose `Z_E` does not fit; `false` (`"off"`): a solve per coupling pass.
    pub interface_condensation: InterfaceCondensation,
    /// Precision of the per-step solve: `"single"` rounds the f64 factor of the effective
    /// stiffness to f32 for the step solves, which are bound by memory bandwidth (43 -> 26 ms
    /// on the default mesh, measured by the `soil_step` bench); the condensation, static start
    /// and all state arithmetic stay f64, and the step solves for the increment of the state.
    /// Measured: 3e-7 of the displacement and deviator stress
    /// (`single_precision_steps_match_double_precision`); over the default passage's first
    /// 0.3 s, 2e-6 of the peak displacements and 2e-5 of the peak accelerations. `"double"`
    /// where round-off equality matters (tests against the direct or monolithic solution).
    pub step_precision: Precision,
    /// Precision the factors are computed and held in: `"double"`, or `"single"` (half the
    /// memory, for meshes whose f64 factors do not fit: the paper-size mesh's 2.1e9 entries
    /// take 8.5 GB instead of 17). With f32 factors every solve that needs f64 accuracy (the
    /// static start, the interface condensation, the voids' correction, and the steps with
    /// `step_precision = "double"`) is refined against the f64 matrix until its correction is
    /// below 1e-12 of the solution ([`tttz_numerics::sparse::refinement`]; measured:
    /// `single_factors_equal_double_factors`); single-precision steps solve on the f32 factor
    /// directly, as they do on the rounded f64 factor.
    pub factor_precision: Precision,
    /// With single-precision steps, drop the rows of the step factor's 8-column panels whose
    /// entries are all below this fraction of the row's diagonal entry of `L`
    /// ([`tttz_numerics::sparse::panel_factor`]); 0 keeps the whole factor. The step matrix is
    /// dominated by its mass term, so its factor decays fast with the distance between DOFs:
    /// on the default mesh 1e-8 keeps 26% of the factor's entries and the step's solve takes
    /// 8 ms instead of 28 ms, with the error of the f32 solve unchanged (1.5e-7 of the
    /// solution, measured: `cargo bench -p soil-node --bench step_factor_drop`; over steps:
    /// `dropped_factor_steps_match_double_precision`).
    pub factor_drop_tolerance: f64,
    /// Drop the entries of `Z_E`'s columns (the interface condensation's step response to a
    /// unit load at each interface node) below this fraction of their column's largest
    /// ([`tttz_numerics::sparse::dropped_columns`]); 0 keeps them all. The columns decay fast away from
    /// their node, for the reason the factor does: on the default mesh 1e-8 keeps 7.6% of
    /// `Z_E`, and the two passes over it per speculative step read a tenth of the memory
    /// (README "The default study (measured)": the default study's results and the soil's
    /// calls with 0 and 1e-8; "Benchmarks": the `soil_step` bench).
    pub interface_drop_tolerance: f64,
    /// With f32 factors kept whole (`factor_precision = "single"`, `factor_drop_tolerance =
    /// 0`), hold the step and static factors one at a time: the one a solve does not use waits
    /// in a temporary file (unlinked at once, so its space is freed when the node exits, also
    /// when it fails; [`tttz_numerics::sparse::spill`]). On the paper-size mesh the two take
    /// 8.5 GB each, 22.3 GB of the machine's 23 with both held (measured); the price is a
    /// write and a read of a factor where a run turns from its static start to its steps
    /// (README "The paper's Table 1"). `false` holds both.
    pub idle_factor_on_disk: bool,
    /// Compute each step on a worker thread while the partners iterate on the window, from
    /// predicted support forces, and correct it by linearity at the commit (see
    /// [`super::speculation`]; needs `interface_condensation`). The results are the same to round-off;
    /// `false` steps on the main thread after the window has converged.
    pub speculative_steps: bool,
    /// A folder where the setup (factors, condensation) is kept for the next run of the same
    /// soil with the same support points ([`super::setup_cache`]; a study sets it). None: computed
    /// every run.
    pub setup_cache: Option<std::path::PathBuf>,
}

/// A Kelvin-Voigt ground per area (`[soil.outside]`), default the Winkler node's subgrade:
/// K30 = 190 MPa/m and the Lysmer impedance 5.7e5 N s/m³.
#[derive(Debug, Clone, Copy, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct OutsideGround {
    /// N/m³.
    pub stiffness_per_area: f64,
    /// N s/m³.
    pub damping_per_area: f64,
}

impl Default for OutsideGround {
    fn default() -> Self {
        OutsideGround { stiffness_per_area: K30_SUBGRADE, damping_per_area: SUBGRADE_IMPEDANCE }
    }
}

/// How much of the soil is condensed onto the track's support points
/// (`[soil] interface_condensation`; `true` and `false` read as `"full"` and `"off"`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum InterfaceCondensation {
    Off,
    Response,
    Full,
}

impl<'de> Deserialize<'de> for InterfaceCondensation {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        #[derive(Deserialize)]
        #[serde(untagged)]
        enum Given {
            Switch(bool),
            Name(String),
        }
        match Given::deserialize(d)? {
            Given::Switch(true) => Ok(Self::Full),
            Given::Switch(false) => Ok(Self::Off),
            Given::Name(n) => match n.as_str() {
                "full" => Ok(Self::Full),
                "response" => Ok(Self::Response),
                "off" => Ok(Self::Off),
                other => Err(serde::de::Error::custom(format!("unknown interface condensation `{other}`, expected true, false, \"full\", \"response\" or \"off\""))),
            },
        }
    }
}

impl InterfaceCondensation {
    /// Any condensation (coupling passes on the interface response).
    pub fn is_on(self) -> bool {
        self != Self::Off
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Ordering {
    NestedDissection,
    MinimumDegree,
    AlongTrack,
}

impl Default for ContinuumSection {
    fn default() -> Self {
        let (w1, w2) = (2.0 * std::f64::consts::PI * 5.0, 2.0 * std::f64::consts::PI * 50.0);
        let zeta = 0.02;
        ContinuumSection {
            model: None,
            geometry: Geometry::default(),
            materials: Materials::default(),
            rayleigh_alpha: 2.0 * zeta * w1 * w2 / (w1 + w2),
            rayleigh_beta: 2.0 * zeta / (w1 + w2),
            boundary_alpha_normal: 1.33,
            boundary_alpha_tangential: 0.67,
            monitors: vec![14.2, 31.7],
            newmark: NewmarkParameters::default(),
            ordering: Ordering::MinimumDegree,
            outside: OutsideGround::default(),
            interface_condensation: InterfaceCondensation::Full,
            step_precision: Precision::Single,
            factor_precision: Precision::Double,
            factor_drop_tolerance: 1e-8,
            interface_drop_tolerance: 1e-8,
            idle_factor_on_disk: true,
            speculative_steps: true,
            setup_cache: None,
        }
    }
}


impl ContinuumSection {
    /// Parse and check `[soil]`; every error names its field.
    pub fn parse(text: &str) -> Result<Self, SolverError> {
        // A zone the scenario gives in part keeps the defaults of the rest of its properties.
        let m = Materials::default();
        let defaults: Vec<(String, toml::Table)> = Zone::ALL.iter().map(|z| (z.as_str().to_string(), section::as_table(&m.of(*z)))).collect();
        let text = section::fill_named_tables(Role::Soil.as_str(), text, "materials", &defaults)?;
        let s: ContinuumSection = section::parse(Role::Soil.as_str(), &text)?;
        s.validate()?;
        Ok(s)
    }

    fn validate(&self) -> Result<(), SolverError> {
        let g = &self.geometry;
        g.validate("soil.geometry")?;
        for z in Zone::ALL {
            let m = self.materials.of(z);
            section::elastic_material(format!("soil.materials.{}", z.as_str()), m.youngs_modulus, m.poisson, m.density)?;
        }
        section::non_negative("soil.rayleigh_alpha", self.rayleigh_alpha)?;
        section::non_negative("soil.rayleigh_beta", self.rayleigh_beta)?;
        section::non_negative("soil.boundary_alpha_normal", self.boundary_alpha_normal)?;
        section::non_negative("soil.boundary_alpha_tangential", self.boundary_alpha_tangential)?;
        for (i, &x) in self.monitors.iter().enumerate() {
            section::inside(format!("soil.monitors[{i}]"), x, g.x_min, g.x_max, "soil model")?;
        }
        section::positive("soil.outside.stiffness_per_area", self.outside.stiffness_per_area)?;
        section::non_negative("soil.outside.damping_per_area", self.outside.damping_per_area)?;
        if !(0.0..=1e-4).contains(&self.interface_drop_tolerance) {
            return Err(SolverError::config("soil.interface_drop_tolerance", format!("{} must be between 0 (keep all of Z_E) and 1e-4", self.interface_drop_tolerance)));
        }
        if !(0.0..=1e-4).contains(&self.factor_drop_tolerance) {
            return Err(SolverError::config("soil.factor_drop_tolerance", format!("{} must be between 0 (keep the whole factor) and 1e-4 (the error grows with it: 1.7e-4 of the solution at 1e-4)", self.factor_drop_tolerance)));
        }
        self.newmark.validate().map_err(|r| SolverError::config("soil.newmark", r))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// One property of a zone given alone keeps the zone's defaults for the rest.
    #[test]
    fn a_zone_given_in_part_keeps_its_other_defaults() {
        let s = ContinuumSection::parse("[materials.body]\nyoungs_modulus = 80.0e6\n").unwrap();
        let d = Materials::default();
        assert_eq!(s.materials.body.youngs_modulus, 80.0e6);
        assert_eq!((s.materials.body.poisson, s.materials.body.density), (d.body.poisson, d.body.density));
        assert_eq!(s.materials.gravel.youngs_modulus, d.gravel.youngs_modulus);
        let e = ContinuumSection::parse("[materials.body]\npoisson = 0.5\n").unwrap_err();
        assert_eq!(e.field(), Some("soil.materials.body.poisson"), "{e}");
    }

    /// `interface_condensation` reads a switch or a name; anything else names the field.
    #[test]
    fn interface_condensation_reads_a_switch_or_a_name() {
        for (given, mode) in [("true", InterfaceCondensation::Full), ("false", InterfaceCondensation::Off), ("\"full\"", InterfaceCondensation::Full), ("\"response\"", InterfaceCondensation::Response), ("\"off\"", InterfaceCondensation::Off)] {
            assert_eq!(ContinuumSection::parse(&format!("interface_condensation = {given}\n")).unwrap().interface_condensation, mode, "{given}");
        }
        assert_eq!(ContinuumSection::default().interface_condensation, InterfaceCondensation::Full);
        let e = ContinuumSection::parse("interface_condensation = \"partial\"\n").unwrap_err();
        assert!(e.to_string().contains("interface_condensation") && e.to_string().contains("response"), "{e}");
    }
}
