//! Every writer to a temp dir, read back: PNG signature, size and full decode; the .vtu and
//! .pvd XML; the HTML's figures and table. Set TTTZ_REPORT_KEEP=1 to keep the files.

use std::path::{Path, PathBuf};

use tttz_report::{
    HeatMap, LinePlot, ReportError, Series, Table, UnstructuredGrid, write_heat_map,
    write_index_html, write_line_plot, write_pvd, write_vtu,
};

/// A fresh directory for one test, removed on drop unless TTTZ_REPORT_KEEP is set.
struct OutDir(PathBuf);

impl OutDir {
    fn new(test: &str) -> Self {
        let dir = std::env::temp_dir().join(format!("tttz-report-{}-{test}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).unwrap();
        Self(dir)
    }

    fn join(&self, file: &str) -> PathBuf {
        self.0.join(file)
    }
}

impl Drop for OutDir {
    fn drop(&mut self) {
        if std::env::var_os("TTTZ_REPORT_KEEP").is_none() {
            let _ = std::fs::remove_dir_all(&self.0);
        } else {
            eprintln!("kept {}", self.0.display());
        }
    }
}

/// Checks the PNG signature, reads width and height from the IHDR chunk by hand, decodes
/// the whole image with `png` and returns (width, height, number of distinct colours).
fn read_png(path: &Path) -> (u32, u32, usize) {
    let bytes = std::fs::read(path).unwrap();
    assert_eq!(
        &bytes[..8],
        b"\x89PNG\r\n\x1a\n",
        "PNG signature of {}",
        path.display()
    );
    assert_eq!(&bytes[12..16], b"IHDR");
    let width = u32::from_be_bytes(bytes[16..20].try_into().unwrap());
    let height = u32::from_be_bytes(bytes[20..24].try_into().unwrap());

    let mut reader = png::Decoder::new(std::io::Cursor::new(&bytes))
        .read_info()
        .unwrap();
    let mut pixels = vec![0; reader.output_buffer_size().unwrap()];
    let frame = reader.next_frame(&mut pixels).unwrap();
    assert_eq!((frame.width, frame.height), (width, height));
    assert_eq!(frame.color_type, png::ColorType::Rgb);
    let colours: std::collections::HashSet<&[u8]> =
        pixels[..frame.buffer_size()].chunks(3).collect();
    (width, height, colours.len())
}

fn settlement_plot() -> LinePlot {
    let cycles: Vec<f64> = (0..=12).map(|k| 10f64.powf(k as f64 * 0.5)).collect();
    let settlement = |a: f64| cycles.iter().map(|n| a * n.powf(0.2)).collect::<Vec<_>>();
    let mut with_gap = settlement(0.8);
    with_gap[5] = f64::NAN;
    LinePlot {
        title: "Settlement at the abutment".into(),
        x_label: "load cycles N (-)".into(),
        y_label: "settlement (mm)".into(),
        series: vec![
            Series::new("surface layer", cycles.clone(), settlement(1.0)),
            Series::new("bed bottom", cycles.clone(), with_gap),
            Series::new("", vec![0.0, 1e3], vec![2.0, 3.0]),
        ],
        log_x: true,
        markers: true,
        y_limit: Some((15.0, "design limit 15 mm".into())),
    }
}

#[test]
fn line_plot_is_a_png_of_1000_by_600() {
    let dir = OutDir::new("line");
    let path = dir.join("settlement.png");
    write_line_plot(&path, &settlement_plot()).unwrap();
    let (width, height, colours) = read_png(&path);
    assert_eq!((width, height), tttz_report::plot::LINE_PLOT_SIZE);
    assert_eq!((width, height), (1000, 600));
    assert!(
        colours > 10,
        "lines, text and antialiasing give many colours, got {colours}"
    );

    let linear = LinePlot {
        log_x: false,
        markers: false,
        y_limit: None,
        ..settlement_plot()
    };
    write_line_plot(&dir.join("linear.png"), &linear).unwrap();
    assert_eq!(read_png(&dir.join("linear.png")).0, 1000);
}

#[test]
fn line_plot_without_plottable_points_is_a_png_with_a_message() {
    let dir = OutDir::new("line-empty");
    let cases = [
        ("none.png", LinePlot::new("nothing", "x (m)", "y (m)")),
        (
            "nan.png",
            LinePlot {
                series: vec![Series::new(
                    "nan",
                    vec![f64::NAN, 1.0],
                    vec![1.0, f64::INFINITY],
                )],
                ..LinePlot::default()
            },
        ),
        (
            "nonpositive.png",
            LinePlot {
                series: vec![Series::new("zero", vec![0.0, -1.0], vec![1.0, 2.0])],
                log_x: true,
                ..LinePlot::default()
            },
        ),
        (
            "one-point.png",
            LinePlot {
                series: vec![Series::new("one", vec![3.0], vec![0.0])],
                ..LinePlot::default()
            },
        ),
        (
            "constant.png",
            LinePlot {
                series: vec![Series::new("flat", vec![1.0, 1.0], vec![5.0, 5.0])],
                log_x: true,
                y_limit: Some((5.0, String::new())),
                ..LinePlot::default()
            },
        ),
    ];
    for (file, plot) in cases {
        let path = dir.join(file);
        write_line_plot(&path, &plot).unwrap();
        let (width, height, colours) = read_png(&path);
        assert_eq!((width, height), (1000, 600), "{file}");
        assert!(colours > 2, "{file} has text");
    }
}

#[test]
fn line_plot_series_of_unequal_lengths_is_an_error_naming_the_file() {
    let dir = OutDir::new("line-bad");
    let path = dir.join("bad.png");
    let plot = LinePlot {
        series: vec![Series::new("short", vec![1.0, 2.0], vec![1.0])],
        ..LinePlot::default()
    };
    let error = write_line_plot(&path, &plot).unwrap_err();
    assert!(matches!(error, ReportError::InvalidData { .. }), "{error}");
    assert!(
        error.to_string().contains("bad.png") && error.to_string().contains("short"),
        "{error}"
    );
    assert!(!path.exists());

    let missing = dir.join("no-such-dir").join("plot.png");
    let error = write_line_plot(&missing, &settlement_plot()).unwrap_err();
    assert!(matches!(error, ReportError::Io { .. }), "{error}");
    assert!(error.to_string().contains("plot.png"), "{error}");
}

fn energy_map() -> HeatMap {
    let x: Vec<f64> = (0..60).map(|i| -10.0 + 0.5 * i as f64).collect();
    let y: Vec<f64> = (1..=8).map(f64::from).collect();
    let mut values: Vec<Vec<f64>> = y
        .iter()
        .map(|&step| {
            x.iter()
                .map(|&xi| step * (-(xi * xi) / 20.0).exp() * 1e3)
                .collect()
        })
        .collect();
    values[3][7] = f64::NAN;
    HeatMap {
        title: "Energy density".into(),
        x_label: "x along track (m)".into(),
        y_label: "jump step (-)".into(),
        colour_label: "energy density (J/m³)".into(),
        x,
        y,
        values,
        colour_range: None,
    }
}

#[test]
fn heat_map_is_a_png_of_1000_by_600() {
    let dir = OutDir::new("heat");
    let path = dir.join("energy.png");
    write_heat_map(&path, &energy_map()).unwrap();
    let (width, height, colours) = read_png(&path);
    assert_eq!((width, height), (1000, 600));
    assert!(
        colours > 50,
        "a colour scale has many colours, got {colours}"
    );

    let one_cell = HeatMap {
        x: vec![2.0],
        y: vec![5.0],
        values: vec![vec![1.0]],
        ..HeatMap::default()
    };
    write_heat_map(&dir.join("one.png"), &one_cell).unwrap();
    let fixed = HeatMap {
        colour_range: Some((0.0, 2e3)),
        ..energy_map()
    };
    write_heat_map(&dir.join("fixed.png"), &fixed).unwrap();
    let empty = HeatMap {
        title: "empty".into(),
        ..HeatMap::default()
    };
    write_heat_map(&dir.join("empty.png"), &empty).unwrap();
    for file in ["one.png", "fixed.png", "empty.png"] {
        assert_eq!(read_png(&dir.join(file)).0, 1000, "{file}");
    }
}

#[test]
fn heat_map_of_the_wrong_shape_is_an_error() {
    let dir = OutDir::new("heat-bad");
    let mut ragged = energy_map();
    ragged.values[2].pop();
    let not_monotonic = HeatMap {
        y: vec![1.0, 3.0, 2.0, 4.0, 5.0, 6.0, 7.0, 8.0],
        ..energy_map()
    };
    let bad_range = HeatMap {
        colour_range: Some((1.0, 1.0)),
        ..energy_map()
    };
    for (what, map) in [
        ("row 2", ragged),
        ("strictly", not_monotonic),
        ("colour range", bad_range),
    ] {
        let error = write_heat_map(&dir.join("bad.png"), &map).unwrap_err();
        assert!(matches!(error, ReportError::InvalidData { .. }), "{error}");
        assert!(
            error.to_string().contains(what) && error.to_string().contains("bad.png"),
            "{error}"
        );
    }
}

/// Two unit cubes side by side along x: 3 x 2 x 2 = 12 points.
fn two_hexahedra() -> UnstructuredGrid {
    let mut points = Vec::new();
    for z in 0..2 {
        for y in 0..2 {
            for x in 0..3 {
                points.push([x as f64, y as f64, z as f64]);
            }
        }
    }
    let id = |x: usize, y: usize, z: usize| x + 3 * y + 6 * z;
    let hexahedron = |x: usize| {
        [
            id(x, 0, 0),
            id(x + 1, 0, 0),
            id(x + 1, 1, 0),
            id(x, 1, 0),
            id(x, 0, 1),
            id(x + 1, 0, 1),
            id(x + 1, 1, 1),
            id(x, 1, 1),
        ]
    };
    let n = points.len();
    UnstructuredGrid {
        point_vectors: vec![(
            "displacement (m)".into(),
            points.iter().map(|p| [0.0, 0.0, -1e-3 * p[0]]).collect(),
        )],
        point_scalars: vec![(
            "settlement (m)".into(),
            (0..n).map(|i| 1.25e-4 * i as f64).collect(),
        )],
        cell_scalars: vec![("dissipated energy (J/m³)".into(), vec![1.5, 2.5])],
        hexahedra: vec![hexahedron(0), hexahedron(1)],
        points,
    }
}

/// The value of `attribute="..."` in the first tag at or after `from`.
fn attribute<'a>(xml: &'a str, attribute: &str) -> &'a str {
    let key = format!("{attribute}=\"");
    let start = xml.find(&key).unwrap_or_else(|| panic!("no {attribute}")) + key.len();
    &xml[start..start + xml[start..].find('"').unwrap()]
}

/// The whitespace-separated values of the `<DataArray Name="name" ...>`.
fn data_array<'a>(xml: &'a str, name: &str) -> Vec<&'a str> {
    let tag = xml
        .find(&format!("Name=\"{name}\""))
        .unwrap_or_else(|| panic!("no DataArray {name}"));
    let start = tag + xml[tag..].find('>').unwrap() + 1;
    let end = start + xml[start..].find("</DataArray>").unwrap();
    xml[start..end].split_whitespace().collect()
}

#[test]
fn vtu_of_two_hexahedra_parses_back() {
    let dir = OutDir::new("vtu");
    let path = dir.join("soil_000.vtu");
    let grid = two_hexahedra();
    write_vtu(&path, &grid).unwrap();
    let xml = std::fs::read_to_string(&path).unwrap();

    assert!(xml.starts_with("<?xml version=\"1.0\"?>"));
    assert_eq!(attribute(&xml, "type"), "UnstructuredGrid");
    assert_eq!(attribute(&xml, "NumberOfPoints"), "12");
    assert_eq!(attribute(&xml, "NumberOfCells"), "2");
    assert_eq!(
        xml.matches("<DataArray").count(),
        xml.matches("</DataArray>").count()
    );

    let connectivity: Vec<usize> = data_array(&xml, "connectivity")
        .iter()
        .map(|v| v.parse().unwrap())
        .collect();
    assert_eq!(connectivity.len(), 16);
    assert_eq!(connectivity, grid.hexahedra.concat());
    assert_eq!(data_array(&xml, "offsets"), ["8", "16"]);
    assert_eq!(data_array(&xml, "types"), ["12", "12"]);

    let points_start = xml.find("<Points>").unwrap();
    let points = &xml[points_start..xml.find("</Points>").unwrap()];
    assert_eq!(attribute(points, "NumberOfComponents"), "3");
    let start = points.find("format=\"ascii\">").unwrap() + "format=\"ascii\">".len();
    let coordinates: Vec<f64> = points[start..points.find("</DataArray>").unwrap()]
        .split_whitespace()
        .map(|v| v.parse().unwrap())
        .collect();
    assert_eq!(coordinates, grid.points.concat());

    let settlement: Vec<f64> = data_array(&xml, "settlement (m)")
        .iter()
        .map(|v| v.parse().unwrap())
        .collect();
    assert_eq!(
        settlement, grid.point_scalars[0].1,
        "values read back exactly"
    );
    assert_eq!(data_array(&xml, "displacement (m)").len(), 36);
    assert_eq!(
        data_array(&xml, "dissipated energy (J/m³)"),
        ["1.5e0", "2.5e0"]
    );
    let cell_data = &xml[xml.find("<CellData").unwrap()..xml.find("</CellData>").unwrap()];
    assert!(cell_data.contains("dissipated energy"));
}

#[test]
fn vtu_with_bad_indices_lengths_or_values_is_an_error() {
    let dir = OutDir::new("vtu-bad");
    let path = dir.join("bad.vtu");
    let mut out_of_range = two_hexahedra();
    out_of_range.hexahedra[1][6] = 12;
    let mut short_field = two_hexahedra();
    short_field.point_scalars[0].1.pop();
    let mut not_finite = two_hexahedra();
    not_finite.cell_scalars[0].1[1] = f64::NAN;
    let mut repeated = two_hexahedra();
    repeated
        .point_scalars
        .push(repeated.point_scalars[0].clone());
    for (what, grid) in [
        ("point 12", out_of_range),
        ("11 values", short_field),
        ("NaN", not_finite),
        ("twice", repeated),
    ] {
        let error = write_vtu(&path, &grid).unwrap_err();
        assert!(matches!(error, ReportError::InvalidData { .. }), "{error}");
        assert!(
            error.to_string().contains(what) && error.to_string().contains("bad.vtu"),
            "{what}: {error}"
        );
    }
    write_vtu(&dir.join("empty.vtu"), &UnstructuredGrid::default()).unwrap();
}

#[test]
fn pvd_lists_its_datasets() {
    let dir = OutDir::new("pvd");
    let entries: Vec<(f64, String)> = [0.0, 1e5, 6_408_441.0]
        .iter()
        .enumerate()
        .map(|(i, &t)| (t, format!("soil_{i:03}.vtu")))
        .collect();
    write_pvd(&dir.join("soil.pvd"), &entries).unwrap();
    let xml = std::fs::read_to_string(dir.join("soil.pvd")).unwrap();
    assert_eq!(attribute(&xml, "type"), "Collection");
    let datasets: Vec<&str> = xml.lines().filter(|l| l.contains("<DataSet")).collect();
    assert_eq!(datasets.len(), 3);
    for (line, (time, file)) in datasets.iter().zip(&entries) {
        assert_eq!(attribute(line, "file"), file);
        assert_eq!(attribute(line, "timestep").parse::<f64>().unwrap(), *time);
    }
    assert_eq!(attribute(datasets[2], "timestep"), "6408441");

    let error = write_pvd(&dir.join("bad.pvd"), &[(f64::NAN, "a.vtu".into())]).unwrap_err();
    assert!(matches!(error, ReportError::InvalidData { .. }), "{error}");
}

#[test]
fn index_html_has_each_image_and_table_row() {
    let dir = OutDir::new("html");
    let images = vec![
        (
            "settlement.png".to_string(),
            "Settlement against load cycles".to_string(),
        ),
        (
            "energy.png".to_string(),
            "Energy density <along> the track & steps".to_string(),
        ),
    ];
    let table = Table {
        header: vec![
            "jump step".into(),
            "cycles N".into(),
            "max settlement (mm)".into(),
        ],
        rows: vec![
            vec!["1".into(), "100000".into(), "1.25".into()],
            vec!["2".into(), "600000".into(), "2.50".into()],
        ],
    };
    let path = dir.join("index.html");
    write_index_html(
        &path,
        "tttz run quick",
        "First paragraph.\n\nSecond paragraph.",
        &images,
        &table,
    )
    .unwrap();
    let html = std::fs::read_to_string(&path).unwrap();

    assert!(html.starts_with("<!DOCTYPE html>"));
    assert!(
        html.contains("<style>") && !html.contains("<link"),
        "self-contained"
    );
    assert!(html.contains("<title>tttz run quick</title>"));
    assert_eq!(html.matches("<p>").count(), 2);
    assert!(
        html.contains(r#"<img src="settlement.png""#) && html.contains(r#"<img src="energy.png""#)
    );
    assert!(html.contains("Settlement against load cycles"));
    assert!(
        html.contains("Energy density &lt;along&gt; the track &amp; steps"),
        "captions are escaped"
    );
    assert!(html.contains("<th>max settlement (mm)</th>"));
    assert!(html.contains("<tr><td>1</td><td>100000</td><td>1.25</td></tr>"));
    assert!(html.contains("<tr><td>2</td><td>600000</td><td>2.50</td></tr>"));

    write_index_html(&dir.join("bare.html"), "bare", "", &[], &Table::default()).unwrap();
    assert!(
        !std::fs::read_to_string(dir.join("bare.html"))
            .unwrap()
            .contains("<table>")
    );
}
