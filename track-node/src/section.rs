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
    /// The members' elements: `"plate"`, the paper's (Mindlin-plate slabs, double-beam
    /// baseplates, Eq. 7 over the whole footprint), or `"beam"`, slabs and baseplates as beams
    /// with a rigid roll on point springs (the track before issue 17, kept for comparison).
    pub elements: TrackElements,
    /// With `elements = "plate"`: the x range `[from, to]` (m) whose baseplate units, with their
    /// slabs, are plates; the units wholly outside it stay beams. Default: the whole track. A
    /// study needs the plate where the soil model is: beyond it the track stands on the outside
    /// ground, whose response a beam carries as well (README, "The plate track").
    pub plate_region: Option<[f64; 2]>,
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
    /// Answer a trial that changes only the wheel-rail forces of the step from the rails'
    /// receptance instead of a solve, and solve once the forces the step accepts
    /// (`crate::receptance`; the same outputs to rounding). `false`: solve every trial.
    pub receptance: bool,
}

/// The members' element family (`[track] elements`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum TrackElements {
    Plate,
    Beam,
}

/// The slab's MITC4 plate mesh (`elements = "plate"`): nodes at the slab ends and at every
/// rail seat along the track, at the edges and under both rails across it; the counts
/// subdivide the intervals between them. The defaults (2, 1, 1, and 1 double-beam element per
/// fastener) put the baseplate's deflection under a wheel within 0.8% of a 16 times finer
/// mesh's, the slab's within 6% (its dent into the filling layer: README, "The plate track").
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SlabPlate {
    /// Elements between two fasteners (and from a slab end to its first fastener, at most
    /// this size).
    pub elements_per_fastener: usize,
    /// Elements between the rail seats across the slab.
    pub elements_between_rails: usize,
    /// Elements from a rail seat to the slab's edge.
    pub elements_outside_rails: usize,
}

impl Default for SlabPlate {
    fn default() -> Self {
        SlabPlate { elements_per_fastener: 2, elements_between_rails: 1, elements_outside_rails: 1 }
    }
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
    /// The rail seat on a plate slab (`elements = "plate"`), along × across, m: the fastener
    /// presses on the slab over this area, not at a point (under a point force a Mindlin
    /// plate's deflection is singular). The CHN60 rail foot is 0.15 m wide (TB/T 2344); the
    /// WJ-8 rail pad 0.185 m long (TB/T 3395.3).
    pub seat_length: f64,
    pub seat_width: f64,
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
    /// The plate mesh (`elements = "plate"`).
    pub plate: SlabPlate,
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
    /// Double-beam elements between two fasteners (`elements = "plate"`).
    pub elements_per_fastener: usize,
}

/// How the track meets the soil: `points_across` support points per baseplate node share the
/// width (for `rail_beam`, one point per rail node standing for its length x 1 m). The springs
/// and dashpots per area at these points are interface parameters
/// ([`tttz_node::interfaces::SupportInterface`]), read by both track and soil.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Support {
    /// `elements = "beam"`: points per baseplate node across the width (each standing for its
    /// strip). `elements = "plate"`: Gauss-Legendre points across the width per point along:
    /// the support springs are Eq. 7's distributed springs integrated over the footprint.
    pub points_across: usize,
    /// `elements = "plate"`: Gauss-Legendre points along each baseplate element.
    pub gauss_along: usize,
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
            elements: TrackElements::Plate,
            plate_region: None,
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
            receptance: true,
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
        Fastener { spacing: 0.63, stiffness: 6.0e7, damping: 4.77e4, seat_length: 0.185, seat_width: 0.15 }
    }
}
impl Default for Slab {
    fn default() -> Self {
        Slab { length: 5.6, width: 2.5, thickness: 0.21, gap: 0.07, youngs_modulus: 3.6e10, density: 2500.0, poisson: 0.2, plate: SlabPlate::default() }
    }
}
impl Default for Filling {
    fn default() -> Self {
        Filling { thickness: 0.09, youngs_modulus: 3.25e10, damping_per_area: 1.0e7 }
    }
}
impl Default for Baseplate {
    fn default() -> Self {
        Baseplate { width: 3.1, thickness: 0.3, youngs_modulus: 3.25e10, density: 2500.0, poisson: 0.2, slabs_per_unit: 3, gap: 0.02, elements_per_fastener: 1 }
    }
}
impl Default for Support {
    fn default() -> Self {
        Support { points_across: 3, gauss_along: 2, voids: Vec::new() }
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
    /// half a fastener spacing; with plates, plates over the whole track, an upper bound when
    /// `plate_region` limits them): the size guard before anything is built.
    pub fn estimated_dofs(&self) -> f64 {
        let fasteners = self.length / self.fastener.spacing;
        let rail = fasteners * self.rail_elements_per_fastener as f64 + 1.0;
        match self.elements {
            TrackElements::Beam => 4.0 * rail + 2.0 * 3.0 * (2.0 * fasteners + 2.0),
            TrackElements::Plate => {
                let p = &self.slab.plate;
                let across = (p.elements_between_rails + 2 * p.elements_outside_rails + 1) as f64;
                let slabs = self.length / (self.slab.length + self.slab.gap);
                let along = fasteners * p.elements_per_fastener as f64 + 2.0 * slabs;
                4.0 * rail + 3.0 * across * along + 4.0 * (fasteners * self.baseplate.elements_per_fastener as f64 + 1.0)
            }
        }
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
            ("fastener.seat_length", self.fastener.seat_length),
            ("fastener.seat_width", self.fastener.seat_width),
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
        section::count("track.baseplate.elements_per_fastener", self.baseplate.elements_per_fastener, 64)?;
        section::count("track.support.gauss_along", self.support.gauss_along, tttz_numerics::gauss::MAX_POINTS)?;
        if self.elements == TrackElements::Plate {
            section::count("track.support.points_across", self.support.points_across, tttz_numerics::gauss::MAX_POINTS)?;
        }
        let p = &self.slab.plate;
        section::count("track.slab.plate.elements_per_fastener", p.elements_per_fastener, 64)?;
        section::count("track.slab.plate.elements_between_rails", p.elements_between_rails, 64)?;
        section::count("track.slab.plate.elements_outside_rails", p.elements_outside_rails, 64)?;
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
        // After the geometry: a plate mesh is judged on a slab the rails stand on.
        if self.elements == TrackElements::Plate {
            // MITC4 stays accurate for moderate aspect ratios; a plate mesh far from square
            // elements does not represent the slab.
            let along = self.fastener.spacing / p.elements_per_fastener as f64;
            let across = [(2.0 * self.rail_half_gauge / p.elements_between_rails as f64, "elements_between_rails"), ((self.slab.width / 2.0 - self.rail_half_gauge) / p.elements_outside_rails as f64, "elements_outside_rails")];
            for (w, name) in across {
                let ratio = (w / along).max(along / w);
                if ratio > 10.0 {
                    return Err(SolverError::config(
                        format!("track.slab.plate.{name}"),
                        format!("gives plate elements {along:.3} m along by {w:.3} m across the slab, aspect ratio {ratio:.1} (at most 10): choose the counts so the elements are nearly square"),
                    ));
                }
            }
        }
        if let Some([a, b]) = self.plate_region {
            section::finite("track.plate_region", a)?;
            section::finite("track.plate_region", b)?;
            if a >= b {
                return Err(SolverError::config("track.plate_region", format!("[{a}, {b}] m is empty: give [from, to] with from < to")));
            }
        }
        if self.fastener.seat_length > self.fastener.spacing {
            return Err(SolverError::config("track.fastener.seat_length", format!("{} m: rail seats longer than the fastener spacing ({} m) overlap", self.fastener.seat_length, self.fastener.spacing)));
        }
        if self.rail_half_gauge + self.fastener.seat_width / 2.0 > self.slab.width / 2.0 {
            return Err(SolverError::config("track.fastener.seat_width", format!("{} m: the rail seats reach beyond the slab's edge", self.fastener.seat_width)));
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
