//! Parquet plumbing shared by every table dbtrain writes or reads (primitive libraries, datasets,
//! training metrics, bench results): list-of-f64 columns, zstd-compressed atomic writes, and
//! column readers whose errors name the file, the column and the row.

use std::path::Path;

use polars::prelude::*;

use crate::error::InputError;
use crate::files::write_atomic;

/// A column of `name` holding one list of f64 per item.
pub fn list_column<T>(name: &str, items: &[T], values: impl Fn(&T) -> &[f64]) -> Column {
    let lists: Vec<Series> = items
        .iter()
        .map(|item| Series::new("".into(), values(item)))
        .collect();
    Series::new(name.into(), lists).into_column()
}

/// A table to write, one row per item of `rows`, its columns listed once each in order:
/// `TableWriter::new(&rows).u32("epoch", |m| m.epoch as u32).f64("loss", |m| m.loss).write(path)`.
/// Every writer of a dbtrain table goes through it, so a column is one line whose method names
/// its Parquet type (u32, f64, nullable f64, bool, string, list of f64).
pub struct TableWriter<'a, T> {
    rows: &'a [T],
    columns: Vec<Column>,
}

impl<'a, T> TableWriter<'a, T> {
    /// A table of `rows`, no column yet.
    pub fn new(rows: &'a [T]) -> Self {
        TableWriter {
            rows,
            columns: Vec::new(),
        }
    }

    /// Adds the column `name` of one `value` per row.
    fn column<V>(mut self, name: &str, value: impl Fn(&T) -> V) -> Self
    where
        Series: NamedFrom<Vec<V>, [V]>,
    {
        let values: Vec<V> = self.rows.iter().map(value).collect();
        self.columns.push(Column::new(name.into(), values));
        self
    }

    /// Adds a UInt32 column.
    pub fn u32(self, name: &str, value: impl Fn(&T) -> u32) -> Self {
        self.column(name, value)
    }

    /// Adds a Float64 column.
    pub fn f64(self, name: &str, value: impl Fn(&T) -> f64) -> Self {
        self.column(name, value)
    }

    /// Adds a Float64 column whose None values are nulls.
    pub fn opt_f64(self, name: &str, value: impl Fn(&T) -> Option<f64>) -> Self {
        self.column(name, value)
    }

    /// Adds a Boolean column.
    pub fn bool(self, name: &str, value: impl Fn(&T) -> bool) -> Self {
        self.column(name, value)
    }

    /// Adds a String column.
    pub fn text(self, name: &str, value: impl Fn(&T) -> String) -> Self {
        self.column(name, value)
    }

    /// Adds a List(Float64) column (see `list_column`).
    pub fn list_f64(mut self, name: &str, values: impl Fn(&T) -> &[f64]) -> Self {
        self.columns.push(list_column(name, self.rows, values));
        self
    }

    /// Writes the table to `path` as zstd-compressed Parquet, atomically (`write_parquet`).
    pub fn write(self, path: &Path) -> Result<(), InputError> {
        let frame =
            DataFrame::new(self.rows.len(), self.columns).map_err(|e| InputError::Syntax {
                file: path.display().to_string(),
                message: e.to_string(),
            })?;
        write_parquet(frame, path)
    }
}

/// Writes `frame` to `path` as zstd-compressed Parquet, atomically.
pub fn write_parquet(mut frame: DataFrame, path: &Path) -> Result<(), InputError> {
    let mut bytes = Vec::new();
    ParquetWriter::new(&mut bytes)
        .with_compression(ParquetCompression::Zstd(None))
        .finish(&mut frame)
        .map_err(|e| InputError::Syntax {
            file: path.display().to_string(),
            message: e.to_string(),
        })?;
    write_atomic(path, &bytes)
}

/// Reads a whole Parquet file.
pub fn read_parquet(path: &Path) -> Result<DataFrame, InputError> {
    let bytes = std::fs::read(path).map_err(|e| InputError::io(path, e))?;
    ParquetReader::new(std::io::Cursor::new(bytes))
        .finish()
        .map_err(|e| InputError::Syntax {
            file: path.display().to_string(),
            message: format!("not a readable Parquet file: {e}"),
        })
}

/// A table being read, for errors that name its file.
pub struct Table<'a> {
    /// The frame read.
    pub frame: &'a DataFrame,
    /// The file it came from.
    pub file: &'a str,
}

impl Table<'_> {
    /// The column `name`; an error when it is missing.
    pub fn column(&self, name: &str) -> Result<&Column, InputError> {
        self.frame
            .column(name)
            .map_err(|_| InputError::field(self.file, name, "column missing"))
    }

    fn null(&self, name: &str, row: usize) -> InputError {
        InputError::field(self.file, format!("{name}[{row}]"), "null")
    }

    /// Column `name` as values of one numeric type (`typed` picks it), none of them null.
    fn values<T: PolarsNumericType>(
        &self,
        name: &str,
        typed: impl Fn(&Column) -> PolarsResult<&ChunkedArray<T>>,
    ) -> Result<Vec<T::Native>, InputError> {
        let values = typed(self.column(name)?)
            .map_err(|e| InputError::field(self.file, name, e.to_string()))?;
        values
            .iter()
            .enumerate()
            .map(|(i, v)| v.ok_or_else(|| self.null(name, i)))
            .collect()
    }

    /// Column `name` as u32 values, none of them null.
    pub fn u32s(&self, name: &str) -> Result<Vec<u32>, InputError> {
        self.values(name, |c| c.u32())
    }

    /// Column `name` as f64 values, none of them null.
    pub fn f64s(&self, name: &str) -> Result<Vec<f64>, InputError> {
        self.values(name, |c| c.f64())
    }

    /// Column `name` as lists of f64, neither a list nor a value in one null.
    pub fn lists(&self, name: &str) -> Result<Vec<Vec<f64>>, InputError> {
        let values = self
            .column(name)?
            .list()
            .map_err(|e| InputError::field(self.file, name, e.to_string()))?;
        values
            .amortized_iter()
            .enumerate()
            .map(|(i, row)| {
                let row = row.ok_or_else(|| self.null(name, i))?;
                let floats = row.as_ref().f64().map_err(|e| {
                    InputError::field(self.file, format!("{name}[{i}]"), e.to_string())
                })?;
                floats
                    .iter()
                    .collect::<Option<Vec<f64>>>()
                    .ok_or_else(|| self.null(name, i))
            })
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    struct Row {
        id: u32,
        x: f64,
        maybe: Option<f64>,
        flag: bool,
        name: String,
        list: Vec<f64>,
    }

    #[test]
    fn a_table_of_every_column_kind_reads_back_in_order_with_its_types() {
        let rows = [
            Row {
                id: 3,
                x: 0.5,
                maybe: None,
                flag: true,
                name: "a".into(),
                list: vec![1.0, 2.0],
            },
            Row {
                id: 7,
                x: -1.25,
                maybe: Some(4.0),
                flag: false,
                name: "bc".into(),
                list: vec![],
            },
        ];
        let path =
            std::env::temp_dir().join(format!("dbtrain-parquet-io-{}.parquet", std::process::id()));
        TableWriter::new(&rows)
            .u32("id", |r| r.id)
            .f64("x", |r| r.x)
            .opt_f64("maybe", |r| r.maybe)
            .bool("flag", |r| r.flag)
            .text("name", |r| r.name.clone())
            .list_f64("list", |r| &r.list)
            .write(&path)
            .unwrap();
        let frame = read_parquet(&path).unwrap();
        std::fs::remove_file(&path).unwrap();
        let schema: Vec<(String, DataType)> = frame
            .columns()
            .iter()
            .map(|c| (c.name().to_string(), c.dtype().clone()))
            .collect();
        let expected = [
            ("id", DataType::UInt32),
            ("x", DataType::Float64),
            ("maybe", DataType::Float64),
            ("flag", DataType::Boolean),
            ("name", DataType::String),
            ("list", DataType::List(Box::new(DataType::Float64))),
        ];
        let expected: Vec<(String, DataType)> =
            expected.into_iter().map(|(n, t)| (n.into(), t)).collect();
        assert_eq!(schema, expected);
        let file = path.display().to_string();
        let table = Table {
            frame: &frame,
            file: &file,
        };
        assert_eq!(table.u32s("id").unwrap(), [3, 7]);
        assert_eq!(table.f64s("x").unwrap(), [0.5, -1.25]);
        let maybe: Vec<Option<f64>> = table
            .column("maybe")
            .unwrap()
            .f64()
            .unwrap()
            .iter()
            .collect();
        assert_eq!(maybe, [None, Some(4.0)]);
        let flags: Vec<Option<bool>> = table
            .column("flag")
            .unwrap()
            .bool()
            .unwrap()
            .iter()
            .collect();
        assert_eq!(flags, [Some(true), Some(false)]);
        let names: Vec<Option<&str>> = table
            .column("name")
            .unwrap()
            .str()
            .unwrap()
            .iter()
            .collect();
        assert_eq!(names, [Some("a"), Some("bc")]);
        assert_eq!(table.lists("list").unwrap(), [vec![1.0, 2.0], vec![]]);
    }
}
