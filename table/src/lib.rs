//! Tables of `f64` columns as Parquet files.
//!
//! A run's heavy records (the interface state of every window, every node's series at every
//! step) are written here instead of as CSV text when `run.records = "full"`: 8 bytes a value
//! instead of about 20 characters, and read by pandas (`pd.read_parquet(path)`), polars, R's
//! arrow, DuckDB. Every column is a required DOUBLE; values are PLAIN-encoded (dictionaries
//! do not pay for measured floats) and Snappy-compressed per page.
//!
//! Rows arrive one at a time ([`TableWriter::push_row`]) and go to disk as a row group every
//! [`ROWS_PER_GROUP`] rows; the file is readable once [`TableWriter::finish`] has written the
//! footer (a run finishes its tables on every exit path, also after a fault).

use std::fs::File;
use std::path::{Path, PathBuf};
use std::sync::Arc;

use parquet::basic::{Compression, Repetition, Type as PhysicalType};
use parquet::column::reader::ColumnReader;
use parquet::data_type::DoubleType;
use parquet::file::properties::WriterProperties;
use parquet::file::reader::{FileReader, SerializedFileReader};
use parquet::file::writer::SerializedFileWriter;
use parquet::schema::types::Type;

/// Rows buffered before a row group is written (1,024 rows of the default passage's 2,194
/// interface columns: 18 MB in memory at most).
pub const ROWS_PER_GROUP: usize = 1024;

#[derive(Debug, thiserror::Error)]
pub enum TableError {
    #[error("{path}: {source}")]
    Io { path: PathBuf, source: std::io::Error },
    #[error("{path}: {source}")]
    Parquet { path: PathBuf, source: parquet::errors::ParquetError },
    #[error("{path}: a row of {got} values for {expected} columns")]
    RowLength { path: PathBuf, got: usize, expected: usize },
    #[error("{path}: column `{column}` is not a DOUBLE column")]
    NotDouble { path: PathBuf, column: String },
}

/// A table read back: column names and values, one `Vec` per column.
#[derive(Debug, Clone, PartialEq)]
pub struct Table {
    pub names: Vec<String>,
    pub columns: Vec<Vec<f64>>,
}

impl Table {
    /// The column named `name`.
    pub fn column(&self, name: &str) -> Option<&[f64]> {
        self.names.iter().position(|n| n == name).map(|i| self.columns[i].as_slice())
    }

    pub fn rows(&self) -> usize {
        self.columns.first().map_or(0, Vec::len)
    }
}

/// Writes a table row by row.
pub struct TableWriter {
    path: PathBuf,
    writer: Option<SerializedFileWriter<File>>,
    /// The rows not yet written, column by column.
    pending: Vec<Vec<f64>>,
}

fn schema(names: &[String]) -> Result<Arc<Type>, parquet::errors::ParquetError> {
    let fields = names
        .iter()
        .map(|n| Type::primitive_type_builder(n, PhysicalType::DOUBLE).with_repetition(Repetition::REQUIRED).build().map(Arc::new))
        .collect::<Result<Vec<_>, _>>()?;
    Ok(Arc::new(Type::group_type_builder("records").with_fields(fields).build()?))
}

impl TableWriter {
    /// Create `path` (replacing it) for the columns `names`.
    pub fn create(path: &Path, names: &[String]) -> Result<Self, TableError> {
        let pq = |source| TableError::Parquet { path: path.to_path_buf(), source };
        let file = File::create(path).map_err(|source| TableError::Io { path: path.to_path_buf(), source })?;
        let props = WriterProperties::builder().set_compression(Compression::SNAPPY).set_dictionary_enabled(false).build();
        let writer = SerializedFileWriter::new(file, schema(names).map_err(pq)?, Arc::new(props)).map_err(pq)?;
        Ok(TableWriter { path: path.to_path_buf(), writer: Some(writer), pending: vec![Vec::with_capacity(ROWS_PER_GROUP); names.len()] })
    }

    pub fn push_row(&mut self, row: &[f64]) -> Result<(), TableError> {
        if row.len() != self.pending.len() {
            return Err(TableError::RowLength { path: self.path.clone(), got: row.len(), expected: self.pending.len() });
        }
        for (c, &v) in self.pending.iter_mut().zip(row) {
            c.push(v);
        }
        if self.pending[0].len() >= ROWS_PER_GROUP {
            self.write_group()?;
        }
        Ok(())
    }

    fn write_group(&mut self) -> Result<(), TableError> {
        let Some(writer) = self.writer.as_mut() else { return Ok(()) };
        if self.pending.first().is_none_or(Vec::is_empty) {
            return Ok(());
        }
        let pq = |source| TableError::Parquet { path: self.path.clone(), source };
        let mut group = writer.next_row_group().map_err(pq)?;
        for column in &mut self.pending {
            let mut w = group.next_column().map_err(pq)?.expect("one writer per schema column");
            w.typed::<DoubleType>().write_batch(column, None, None).map_err(pq)?;
            w.close().map_err(pq)?;
            column.clear();
        }
        group.close().map_err(pq)?;
        Ok(())
    }

    /// Write the rows still buffered and the footer.
    pub fn finish(mut self) -> Result<(), TableError> {
        self.close()
    }

    fn close(&mut self) -> Result<(), TableError> {
        self.write_group()?;
        if let Some(writer) = self.writer.take() {
            writer.close().map_err(|source| TableError::Parquet { path: self.path.clone(), source })?;
        }
        Ok(())
    }
}

impl Drop for TableWriter {
    /// A table dropped unfinished (a run ended by an error) is still finished: what was
    /// pushed stays readable.
    fn drop(&mut self) {
        let _ = self.close();
    }
}

/// Write whole columns at once (every column the same length).
pub fn write_columns(path: &Path, names: &[String], columns: &[&[f64]]) -> Result<(), TableError> {
    let mut w = TableWriter::create(path, names)?;
    let rows = columns.first().map_or(0, |c| c.len());
    let mut row = vec![0.0; columns.len()];
    for i in 0..rows {
        for (r, c) in row.iter_mut().zip(columns) {
            *r = c[i];
        }
        w.push_row(&row)?;
    }
    w.finish()
}

/// Read a table of DOUBLE columns.
pub fn read(path: &Path) -> Result<Table, TableError> {
    let pq = |source| TableError::Parquet { path: path.to_path_buf(), source };
    let file = File::open(path).map_err(|source| TableError::Io { path: path.to_path_buf(), source })?;
    let reader = SerializedFileReader::new(file).map_err(pq)?;
    let meta = reader.metadata();
    let names: Vec<String> = meta.file_metadata().schema_descr().columns().iter().map(|c| c.name().to_string()).collect();
    let mut columns = vec![Vec::new(); names.len()];
    for g in 0..reader.num_row_groups() {
        let group = reader.get_row_group(g).map_err(pq)?;
        let rows = group.metadata().num_rows() as usize;
        for (i, column) in columns.iter_mut().enumerate() {
            let ColumnReader::DoubleColumnReader(mut r) = group.get_column_reader(i).map_err(pq)? else {
                return Err(TableError::NotDouble { path: path.to_path_buf(), column: names[i].clone() });
            };
            let start = column.len();
            while column.len() - start < rows {
                let mut values = Vec::with_capacity(rows);
                let (records, _, _) = r.read_records(rows - (column.len() - start), None, None, &mut values).map_err(pq)?;
                column.extend_from_slice(&values);
                if records == 0 {
                    break;
                }
            }
        }
    }
    Ok(Table { names, columns })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rows_written_across_groups_read_back_exactly() {
        let dir = std::env::temp_dir().join(format!("tttz-table-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("t.parquet");
        let names: Vec<String> = ["t_s", "u[0]", "f_N"].iter().map(|s| s.to_string()).collect();
        let n = 2 * ROWS_PER_GROUP + 17;
        let rows: Vec<[f64; 3]> = (0..n).map(|i| [i as f64 * 1e-3, (i as f64).sin() * 1e-4, -1.5e5 + i as f64]).collect();
        {
            let mut w = TableWriter::create(&path, &names).unwrap();
            for r in &rows {
                w.push_row(r).unwrap();
            }
            assert!(matches!(w.push_row(&[1.0]), Err(TableError::RowLength { got: 1, expected: 3, .. })));
            // Dropped unfinished: still readable.
        }
        let t = read(&path).unwrap();
        assert_eq!(t.names, names);
        assert_eq!(t.rows(), n);
        for (i, r) in rows.iter().enumerate() {
            for c in 0..3 {
                assert_eq!(t.columns[c][i].to_bits(), r[c].to_bits());
            }
        }
        let cols: Vec<&[f64]> = t.columns.iter().map(Vec::as_slice).collect();
        write_columns(&dir.join("u.parquet"), &names, &cols).unwrap();
        assert_eq!(read(&dir.join("u.parquet")).unwrap(), t);
        assert_eq!(t.column("f_N").unwrap()[3], -1.5e5 + 3.0);
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
