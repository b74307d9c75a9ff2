//! A self-contained `index.html`: title, introduction, figures and one table, with inline CSS
//! and images referenced by relative path (the page and its images move together).

use std::path::Path;

use crate::ReportError;
use crate::vtk::xml_escape;

/// A table of preformatted cells (the caller formats numbers with their units).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Table {
    pub header: Vec<String>,
    pub rows: Vec<Vec<String>>,
}

const STYLE: &str = "\
body { font-family: system-ui, -apple-system, 'Segoe UI', 'DejaVu Sans', sans-serif; margin: 2em auto; \
max-width: 1060px; padding: 0 1em; color: #222; line-height: 1.45; }
h1 { font-size: 1.6em; border-bottom: 2px solid #ccc; padding-bottom: 0.3em; }
figure { margin: 1.5em 0; }
figure img { max-width: 100%; height: auto; border: 1px solid #ddd; }
figcaption { font-size: 0.95em; color: #444; margin-top: 0.3em; }
table { border-collapse: collapse; margin: 1.5em 0; font-size: 0.95em; }
th, td { border: 1px solid #ccc; padding: 0.3em 0.7em; text-align: right; }
th { background: #f0f0f0; }
td:first-child, th:first-child { text-align: left; }
tbody tr:nth-child(even) { background: #fafafa; }
";

/// Writes an HTML page to `path`: `title` as heading, `intro` as paragraphs (split at blank
/// lines), `table` as the summary under them (left out if it has neither header nor rows),
/// then each image as a figure (`(file, caption)`, `file` relative to the page, linked to
/// itself at full size). All text is escaped, so it may contain `<`, `&` and the like.
pub fn write_index_html(
    path: &Path,
    title: &str,
    intro: &str,
    images: &[(String, String)],
    table: &Table,
) -> Result<(), ReportError> {
    std::fs::write(path, index_html(title, intro, images, table))
        .map_err(|e| ReportError::io(path, e))
}

fn index_html(title: &str, intro: &str, images: &[(String, String)], table: &Table) -> String {
    let mut page = String::new();
    page.push_str("<!DOCTYPE html>\n<html lang=\"en\">\n<head>\n<meta charset=\"utf-8\">\n");
    page.push_str("<meta name=\"viewport\" content=\"width=device-width, initial-scale=1\">\n");
    page.push_str(&format!(
        "<title>{}</title>\n<style>\n{STYLE}</style>\n</head>\n<body>\n",
        xml_escape(title)
    ));
    page.push_str(&format!("<h1>{}</h1>\n", xml_escape(title)));
    for paragraph in intro.split("\n\n").map(str::trim).filter(|p| !p.is_empty()) {
        page.push_str(&format!("<p>{}</p>\n", xml_escape(paragraph)));
    }
    if !table.header.is_empty() || !table.rows.is_empty() {
        page.push_str("<table>\n");
        if !table.header.is_empty() {
            page.push_str("<thead><tr>");
            for cell in &table.header {
                page.push_str(&format!("<th>{}</th>", xml_escape(cell)));
            }
            page.push_str("</tr></thead>\n");
        }
        page.push_str("<tbody>\n");
        for row in &table.rows {
            page.push_str("<tr>");
            for cell in row {
                page.push_str(&format!("<td>{}</td>", xml_escape(cell)));
            }
            page.push_str("</tr>\n");
        }
        page.push_str("</tbody>\n</table>\n");
    }
    for (file, caption) in images {
        let (file, caption) = (xml_escape(file), xml_escape(caption));
        page.push_str(&format!(
            "<figure>\n<a href=\"{file}\"><img src=\"{file}\" alt=\"{caption}\"></a>\n<figcaption>{caption}</figcaption>\n</figure>\n"
        ));
    }
    page.push_str("</body>\n</html>\n");
    page
}
