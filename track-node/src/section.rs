//! The `[track]` section of the scenario for `model = "slab_track"` (CRTS III slab track in the
//! vertical plane). Defaults are the paper's Table A.3 where it gives a value; the others are
//! literature values, cited next to each field and listed in README.md.

use serde::{Deserialize, Serialize};
use tttz_node::{section, SolverError};
use tttz_numerics::newmark::NewmarkParameters;
use tttz_protocol::Role;

#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SlabTrackSection {
    pub model: Option<String>,
    /// x of the first rail node, m (the bridge end of the model).
    pub x_start: f64,
    /// Modelled track length, m.
    pub length: f64,
    /// Rail elements between two fasteners (moving-load resolution).
    pub rail_elements_per_fastener: usize,
    /// Lateral position of each rail, m: half the 1435 mm standard gauge (TB 10621-2014).
    pub rail_half_gauge: f64,
    pub rail: Rail,
    pub fastener: Fastener,
    pub slab: Slab,
    pub filling: Filling,
    pub baseplate: Baseplate,
    pub support: Support,
    /// The rails' lateral bending and torsion (with a spatial train).
    pub lateral: crate::lateral_rails::LateralSection,
    /// x positions where rail, slab and baseplate responses are recorded, m (default: the
    /// paper's points A and B).
    pub monitors: Vec<f64>,
    /// Rayleigh damping of rails, slabs and baseplates: `C = alpha M + beta K` (s⁻¹, s).
    pub rayleigh_alpha: f64,
    pub rayleigh_beta: f64,
    pub newmark: NewmarkParameters,
    /// Gravitational acceleration for the track's own weight on the settled soil, m/s².
    pub gravity: f64,
}

/// CHN60 rail, Table A.3.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Rail {
    /// Young's modulus, Pa.
    pub youngs_modulus: f64,
    /// Second moment of area for vertical bending, m⁴.
    pub second_moment: f64,
    /// Mass per length, kg/m.
    pub mass_per_length: f64,
}

/// WJ-8 fastener (vertical). The paper gives only the spacing (Table A.3); stiffness and damping
/// from Zhai, *Vehicle-Track Coupled Dynamics* (Springer 2020), Table 2.4 (ballastless track):
/// 60 kN/mm and 47.7 kN s/m per rail seat.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Fastener {
    pub spacing: f64,
    pub stiffness: f64,
    pub damping: f64,
}

/// CRTS III track slab, C60 concrete. Size from Table A.3; E = 36 GPa for C60 (GB 50010-2010,
/// Table 4.1.5), density 2500 kg/m³, Poisson 0.2; 70 mm gap between slabs (CRTS III design,
/// the slab pitch 5.67 m of TB 10621).
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Slab {
    pub length: f64,
    pub width: f64,
    pub thickness: f64,
    pub gap: f64,
    pub youngs_modulus: f64,
    pub density: f64,
    pub poisson: f64,
}

/// Self-compacting concrete filling layer between slab and baseplate: Table A.3 gives 0.09 m and
/// 32.5 GPa; its stiffness per area is E / t (the paper's k_sb of Eq. 7b). The damping per area
/// is not in the paper: 1e7 N s/m³, a small fraction of critical (loss factor ~1e-3 at 100 Hz).
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Filling {
    pub thickness: f64,
    pub youngs_modulus: f64,
    pub damping_per_area: f64,
}

/// C40 baseplate: 3.1 m wide, 0.3 m thick (Table A.3); E = 32.5 GPa (GB 50010), density 2500.
/// Baseplate units span `slabs_per_unit` slabs and are separated by `gap` (CRTS III: units of
/// 2-3 slabs with expansion joints of 20 mm).
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Baseplate {
    pub width: f64,
    pub thickness: f64,
    pub youngs_modulus: f64,
    pub density: f64,
    pub poisson: f64,
    pub slabs_per_unit: usize,
    pub gap: f64,
}

/// How the track meets the soil: `points_across` support points per baseplate node share the
/// width (for `rail_beam`, one point per rail node standing for its length x 1 m). The springs
/// and dashpots per area at these points are interface parameters
/// ([`tttz_node::interfaces::SupportInterface`]), read by both track and soil.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Support {
    pub points_across: usize,
    /// Support points (indices in the order of the `track_interface_*` ports) that have lost
    /// contact with the soil: the voids a settled surface leaves under the track (written by the
    /// jump-step study, paper section 4.1 Step 5). They carry no spring; the track stays
    /// linear, so a void does not close under the passing train (see README).
    pub voids: Vec<usize>,
}

impl Default for SlabTrackSection {
    fn default() -> Self {
        SlabTrackSection {
            model: None,
            x_start: -40.0,
            length: 120.0,
            rail_elements_per_fastener: 2,
            rail_half_gauge: 0.7175,
            rail: Rail::default(),
            fastener: Fastener::default(),
            slab: Slab::default(),
            filling: Filling::default(),
            baseplate: Baseplate::default(),
            support: Support::default(),
            lateral: Default::default(),
            monitors: vec![14.2, 31.7],
            // Light Rayleigh damping, 2% near 30 Hz and 300 Hz.
            rayleigh_alpha: 6.85,
            rayleigh_beta: 1.93e-5,
            newmark: NewmarkParameters::default(),
            gravity: 9.81,
        }
    }
}

impl Default for Rail {
    fn default() -> Self {
        Rail { youngs_modulus: 2.059e11, second_moment: 3.217e-5, mass_per_length: 60.64 }
    }
}
impl Default for Fastener {
    fn default() -> Self {
        Fastener { spacing: 0.63, stiffness: 6.0e7, damping: 4.77e4 }
    }
}
impl Default for Slab {
    fn default() -> Self {
        Slab { length: 5.6, width: 2.5, thickness: 0.21, gap: 0.07, youngs_modulus: 3.6e10, density: 2500.0, poisson: 0.2 }
    }
}
impl Default for Filling {
    fn default() -> Self {
        Filling { thickness: 0.09, youngs_modulus: 3.25e10, damping_per_area: 1.0e7 }
    }
}
impl Default for Baseplate {
    fn default() -> Self {
        Baseplate { width: 3.1, thickness: 0.3, youngs_modulus: 3.25e10, density: 2500.0, poisson: 0.2, slabs_per_unit: 3, gap: 0.02 }
    }
}
impl Default for Support {
    fn default() -> Self {
        Support { points_across: 3, voids: Vec::new() }
    }
}

/// Most DOFs of a track model (a 100 km track; a typo guard: the track's matrices are banded,
/// 1.5 kB a DOF).
pub const MAX_DOFS: f64 = 2.0e6;

impl SlabTrackSection {
    /// Parse and check `[track]`; every error names its field.
    pub fn parse(text: &str) -> Result<Self, SolverError> {
        let s: SlabTrackSection = section::parse(Role::Track.as_str(), text)?;
        s.validate()?;
        Ok(s)
    }

    /// The end of the modelled track, m.
    pub fn x_end(&self) -> f64 {
        self.x_start + self.length
    }

    /// DOFs of the mesh, estimated from the section alone (rails, slabs and baseplates at
    /// half a fastener spacing): the size guard before anything is built.
    pub fn estimated_dofs(&self) -> f64 {
        let rail = self.length / self.fastener.spacing * self.rail_elements_per_fastener as f64 + 1.0;
        4.0 * rail + 2.0 * 3.0 * (2.0 * self.length / self.fastener.spacing + 2.0)
    }

    fn validate(&self) -> Result<(), SolverError> {
        let positive = [
            ("length", self.length),
            ("rail_half_gauge", self.rail_half_gauge),
            ("rail.youngs_modulus", self.rail.youngs_modulus),
            ("rail.second_moment", self.rail.second_moment),
            ("rail.mass_per_length", self.rail.mass_per_length),
            ("fastener.spacing", self.fastener.spacing),
            ("fastener.stiffness", self.fastener.stiffness),
            ("slab.length", self.slab.length),
            ("slab.width", self.slab.width),
            ("slab.thickness", self.slab.thickness),
            ("filling.thickness", self.filling.thickness),
            ("filling.youngs_modulus", self.filling.youngs_modulus),
            ("baseplate.width", self.baseplate.width),
            ("baseplate.thickness", self.baseplate.thickness),
        ];
        for (name, v) in positive {
            section::positive(format!("track.{name}"), v)?;
        }
        let non_negative = [
            ("fastener.damping", self.fastener.damping),
            ("slab.gap", self.slab.gap),
            ("baseplate.gap", self.baseplate.gap),
            ("filling.damping_per_area", self.filling.damping_per_area),
            ("rayleigh_alpha", self.rayleigh_alpha),
            ("rayleigh_beta", self.rayleigh_beta),
            ("gravity", self.gravity),
        ];
        for (name, v) in non_negative {
            section::non_negative(format!("track.{name}"), v)?;
        }
        section::finite("track.x_start", self.x_start)?;
        section::elastic_material("track.slab", self.slab.youngs_modulus, self.slab.poisson, self.slab.density)?;
        section::elastic_material("track.baseplate", self.baseplate.youngs_modulus, self.baseplate.poisson, self.baseplate.density)?;
        section::count("track.rail_elements_per_fastener", self.rail_elements_per_fastener, 64)?;
        section::count("track.support.points_across", self.support.points_across, 64)?;
        section::count("track.baseplate.slabs_per_unit", self.baseplate.slabs_per_unit, 1000)?;
        if self.slab.length < 2.0 * self.fastener.spacing {
            return Err(SolverError::config("track.slab.length", "must hold at least two fasteners"));
        }
        if self.length < self.slab.length {
            return Err(SolverError::config("track.length", format!("{} m is shorter than one slab ({} m)", self.length, self.slab.length)));
        }
        if 2.0 * self.rail_half_gauge >= self.slab.width {
            return Err(SolverError::config("track.rail_half_gauge", format!("the rails ({} m apart) must stand on the slab ({} m wide)", 2.0 * self.rail_half_gauge, self.slab.width)));
        }
        if self.slab.width > self.baseplate.width {
            return Err(SolverError::config("track.slab.width", format!("{} m: the slab must rest on the baseplate ({} m wide)", self.slab.width, self.baseplate.width)));
        }
        if self.baseplate.gap > self.slab.gap {
            return Err(SolverError::config("track.baseplate.gap", format!("{} m: a baseplate joint sits in a slab gap and cannot be wider ({} m)", self.baseplate.gap, self.slab.gap)));
        }
        for (i, &x) in self.monitors.iter().enumerate() {
            section::inside(format!("track.monitors[{i}]"), x, self.x_start, self.x_end(), "track")?;
        }
        let dofs = self.estimated_dofs();
        if dofs > MAX_DOFS {
            return Err(SolverError::config("track.length", format!("{:.0} m of track at {} elements per fastener would have about {dofs:.2e} DOFs, more than {MAX_DOFS:.0e}", self.length, self.rail_elements_per_fastener)));
        }
        self.lateral.validate()?;
        self.newmark.validate().map_err(|r| SolverError::config("track.newmark", r))
    }
}
