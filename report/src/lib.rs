//! The files users look at, written from plain caller data: this crate knows nothing about the
//! simulation, only numbers, labels and file names.
//!
//! - [`plot`]: PNG line plots ([`LinePlot`], [`write_line_plot`]), with optional logarithmic x
//!   axis (load cycles) and a dashed limit line.
//! - [`heat_map`]: PNG heat maps with a colour scale bar ([`HeatMap`], [`write_heat_map`]), e.g.
//!   energy density along the track (columns) against jump step or frequency band (rows).
//! - [`vtk`]: VTK XML unstructured grids of hexahedra ([`UnstructuredGrid`], [`write_vtu`]) and
//!   the ParaView `.pvd` collection that makes a time series of them ([`write_pvd`]).
//! - [`html`]: a self-contained `index.html` with figures and a table ([`write_index_html`]).
//!
//! Units are the caller's: the crate draws and writes the numbers it is given and puts the
//! caller's axis labels on them, so labels should name their units ("x along track (m)").
//! PNGs are rendered in memory with `plotters` and an embedded DejaVu Sans font ([`font`]), so
//! they need no system fonts, and encoded with `png`. Bad input (mismatched lengths, node
//! indices out of range, non-finite values where a file format cannot hold them) is a
//! [`ReportError::InvalidData`]; plots of empty or entirely non-finite data are drawn with a
//! "no data" message instead. No function panics on caller data.

pub mod error;
pub mod font;
pub mod heat_map;
pub mod html;
pub mod plot;
mod raster;
pub mod vtk;

pub use error::ReportError;
pub use heat_map::{HeatMap, write_heat_map};
pub use html::{Table, write_index_html};
pub use plot::{LinePlot, Series, write_line_plot};
pub use vtk::{UnstructuredGrid, VTK_HEXAHEDRON, write_pvd, write_vtu};
