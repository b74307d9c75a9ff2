//! VTK XML files for ParaView: an unstructured grid of 8-node hexahedra with point and cell
//! data (`.vtu`, ASCII), and the collection file that makes a time series of them (`.pvd`).
//!
//! Values are written with full `f64` precision (shortest round-trip form) in the caller's
//! units; name the arrays with their unit ("displacement (m)") as ParaView shows the names.

use std::fs::File;
use std::io::{self, BufWriter, Write};
use std::path::Path;

use crate::ReportError;

/// VTK's cell type number of the linear 8-node hexahedron.
pub const VTK_HEXAHEDRON: u8 = 12;

/// A mesh of 8-node hexahedra and the fields on it.
///
/// Each hexahedron lists its 8 point indices (0-based, into `points`) in **VTK order**: the
/// bottom face 0-1-2-3 counter-clockwise seen from above (from the top face), then the top face
/// 4-5-6-7 with node 4 above node 0, 5 above 1 and so on. The caller converts from its own
/// element numbering; this crate does not reorder.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct UnstructuredGrid {
    /// Point coordinates (x, y, z).
    pub points: Vec<[f64; 3]>,
    /// Cells as 8 point indices each, in VTK order.
    pub hexahedra: Vec<[usize; 8]>,
    /// Vector fields at the points: (name, one 3-vector per point).
    pub point_vectors: Vec<(String, Vec<[f64; 3]>)>,
    /// Scalar fields at the points: (name, one value per point).
    pub point_scalars: Vec<(String, Vec<f64>)>,
    /// Scalar fields on the cells: (name, one value per hexahedron).
    pub cell_scalars: Vec<(String, Vec<f64>)>,
}

/// Writes `grid` to `path` as a VTK XML UnstructuredGrid (`.vtu`, version 1.0, ASCII).
///
/// A point index out of range, a field whose length is not the number of points (cells), an
/// empty or repeated field name, or a non-finite value (which VTK's ASCII reader cannot read)
/// is [`ReportError::InvalidData`] naming the field and entry.
pub fn write_vtu(path: &Path, grid: &UnstructuredGrid) -> Result<(), ReportError> {
    validate(grid).map_err(|reason| ReportError::invalid(path, reason))?;
    write_with(path, |out| write_grid(out, grid))
}

/// Writes a ParaView collection (`.pvd`) listing `entries` as (time or step, file name) in
/// the order given; the file names are written as given, normally relative to the `.pvd`'s
/// directory, so the series can be moved as a whole. ParaView's time slider shows the times.
/// A non-finite time is [`ReportError::InvalidData`].
pub fn write_pvd(path: &Path, entries: &[(f64, String)]) -> Result<(), ReportError> {
    if let Some((time, file)) = entries.iter().find(|(t, _)| !t.is_finite()) {
        return Err(ReportError::invalid(
            path,
            format!("the time of {file:?} is {time}"),
        ));
    }
    write_with(path, |out| {
        writeln!(out, r#"<?xml version="1.0"?>"#)?;
        writeln!(
            out,
            r#"<VTKFile type="Collection" version="0.1" byte_order="LittleEndian">"#
        )?;
        writeln!(out, "  <Collection>")?;
        for (time, file) in entries {
            writeln!(
                out,
                r#"    <DataSet timestep="{}" group="" part="0" file="{}"/>"#,
                time_text(*time),
                xml_escape(file)
            )?;
        }
        writeln!(out, "  </Collection>")?;
        writeln!(out, "</VTKFile>")
    })
}

fn write_with(
    path: &Path,
    write: impl FnOnce(&mut BufWriter<File>) -> io::Result<()>,
) -> Result<(), ReportError> {
    let file = File::create(path).map_err(|e| ReportError::io(path, e))?;
    let mut out = BufWriter::new(file);
    write(&mut out)
        .and_then(|()| out.flush())
        .map_err(|e| ReportError::io(path, e))
}

fn validate(grid: &UnstructuredGrid) -> Result<(), String> {
    let (n_points, n_cells) = (grid.points.len(), grid.hexahedra.len());
    check_finite("points", grid.points.iter().flatten())?;
    for (cell, nodes) in grid.hexahedra.iter().enumerate() {
        if let Some(&node) = nodes.iter().find(|&&n| n >= n_points) {
            return Err(format!(
                "hexahedron {cell} refers to point {node} of {n_points}"
            ));
        }
    }
    let mut names = std::collections::HashSet::new();
    let mut check = |kind: &str, name: &str, len: usize, expected: usize| {
        if name.is_empty() {
            return Err(format!("a {kind} field has an empty name"));
        }
        if !names.insert((kind.starts_with("cell"), name.to_string())) {
            return Err(format!("{kind} field {name:?} appears twice"));
        }
        if len != expected {
            return Err(format!(
                "{kind} field {name:?} has {len} values for {expected}"
            ));
        }
        Ok(())
    };
    for (name, values) in &grid.point_vectors {
        check("point vector", name, values.len(), n_points)?;
        check_finite(
            &format!("point vector field {name:?}"),
            values.iter().flatten(),
        )?;
    }
    for (name, values) in &grid.point_scalars {
        check("point scalar", name, values.len(), n_points)?;
        check_finite(&format!("point scalar field {name:?}"), values.iter())?;
    }
    for (name, values) in &grid.cell_scalars {
        check("cell scalar", name, values.len(), n_cells)?;
        check_finite(&format!("cell scalar field {name:?}"), values.iter())?;
    }
    Ok(())
}

fn check_finite<'a>(what: &str, values: impl Iterator<Item = &'a f64>) -> Result<(), String> {
    match values.enumerate().find(|(_, v)| !v.is_finite()) {
        Some((i, v)) => Err(format!("{what}: value {i} (flattened) is {v}")),
        None => Ok(()),
    }
}

fn write_grid(out: &mut impl Write, grid: &UnstructuredGrid) -> io::Result<()> {
    writeln!(out, r#"<?xml version="1.0"?>"#)?;
    writeln!(
        out,
        r#"<VTKFile type="UnstructuredGrid" version="1.0" byte_order="LittleEndian" header_type="UInt64">"#
    )?;
    writeln!(out, "  <UnstructuredGrid>")?;
    writeln!(
        out,
        r#"    <Piece NumberOfPoints="{}" NumberOfCells="{}">"#,
        grid.points.len(),
        grid.hexahedra.len()
    )?;

    let active = |name: Option<&String>, attribute: &str| {
        name.map(|n| format!(r#" {attribute}="{}""#, xml_escape(n)))
            .unwrap_or_default()
    };
    writeln!(
        out,
        "      <PointData{}{}>",
        active(grid.point_scalars.first().map(|f| &f.0), "Scalars"),
        active(grid.point_vectors.first().map(|f| &f.0), "Vectors"),
    )?;
    for (name, values) in &grid.point_scalars {
        write_array(
            out,
            "Float64",
            Some(name),
            1,
            6,
            values.iter().map(|&v| Float(v)),
        )?;
    }
    for (name, values) in &grid.point_vectors {
        write_array(
            out,
            "Float64",
            Some(name),
            3,
            3,
            values.iter().flatten().map(|&v| Float(v)),
        )?;
    }
    writeln!(out, "      </PointData>")?;
    writeln!(
        out,
        "      <CellData{}>",
        active(grid.cell_scalars.first().map(|f| &f.0), "Scalars")
    )?;
    for (name, values) in &grid.cell_scalars {
        write_array(
            out,
            "Float64",
            Some(name),
            1,
            6,
            values.iter().map(|&v| Float(v)),
        )?;
    }
    writeln!(out, "      </CellData>")?;

    writeln!(out, "      <Points>")?;
    write_array(
        out,
        "Float64",
        None,
        3,
        3,
        grid.points.iter().flatten().map(|&v| Float(v)),
    )?;
    writeln!(out, "      </Points>")?;

    writeln!(out, "      <Cells>")?;
    write_array(
        out,
        "Int64",
        Some("connectivity"),
        1,
        8,
        grid.hexahedra.iter().flatten(),
    )?;
    write_array(
        out,
        "Int64",
        Some("offsets"),
        1,
        8,
        (1..=grid.hexahedra.len()).map(|i| 8 * i),
    )?;
    write_array(
        out,
        "UInt8",
        Some("types"),
        1,
        8,
        grid.hexahedra.iter().map(|_| VTK_HEXAHEDRON),
    )?;
    writeln!(out, "      </Cells>")?;

    writeln!(out, "    </Piece>")?;
    writeln!(out, "  </UnstructuredGrid>")?;
    writeln!(out, "</VTKFile>")
}

/// One `<DataArray>` of `components` values per tuple, `per_line` values a line.
fn write_array<T: std::fmt::Display>(
    out: &mut impl Write,
    data_type: &str,
    name: Option<&str>,
    components: usize,
    per_line: usize,
    values: impl Iterator<Item = T>,
) -> io::Result<()> {
    let name = name
        .map(|n| format!(r#" Name="{}""#, xml_escape(n)))
        .unwrap_or_default();
    let components = if components > 1 {
        format!(r#" NumberOfComponents="{components}""#)
    } else {
        String::new()
    };
    writeln!(
        out,
        r#"        <DataArray type="{data_type}"{name}{components} format="ascii">"#
    )?;
    let mut in_line = 0;
    for value in values {
        if in_line == 0 {
            write!(out, "          {value}")?;
        } else {
            write!(out, " {value}")?;
        }
        in_line += 1;
        if in_line == per_line {
            writeln!(out)?;
            in_line = 0;
        }
    }
    if in_line != 0 {
        writeln!(out)?;
    }
    writeln!(out, "        </DataArray>")
}

/// An `f64` written in the shortest form that reads back exactly, with an exponent (`1.5e-7`),
/// which every VTK reader parses.
struct Float(f64);

impl std::fmt::Display for Float {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{:e}", self.0)
    }
}

/// A time for the `.pvd`: plain decimal (`6408441`, `0.25`) unless very large or small.
fn time_text(time: f64) -> String {
    let magnitude = time.abs();
    if magnitude == 0.0 || (1e-4..1e15).contains(&magnitude) {
        format!("{time}")
    } else {
        format!("{time:e}")
    }
}

/// Escapes the five XML special characters for attribute values.
pub(crate) fn xml_escape(text: &str) -> String {
    let mut escaped = String::with_capacity(text.len());
    for c in text.chars() {
        match c {
            '&' => escaped.push_str("&amp;"),
            '<' => escaped.push_str("&lt;"),
            '>' => escaped.push_str("&gt;"),
            '"' => escaped.push_str("&quot;"),
            '\'' => escaped.push_str("&#39;"),
            c => escaped.push(c),
        }
    }
    escaped
}
