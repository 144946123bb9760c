//! Parquet plumbing shared by every table dbtrain writes or reads (primitive libraries, datasets,
//! training metrics, bench results): list-of-f64 columns, zstd-compressed atomic writes, and
//! column readers whose errors name the file, the column and the row.

use std::path::Path;

use polars::prelude::*;

use crate::error::{InputError, write_atomic};

/// A column of `name` holding one list of f64 per item.
pub fn list_column<T>(name: &str, items: &[T], values: impl Fn(&T) -> &[f64]) -> Column {
    let lists: Vec<Series> = items
        .iter()
        .map(|item| Series::new("".into(), values(item)))
        .collect();
    Series::new(name.into(), lists).into_column()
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
