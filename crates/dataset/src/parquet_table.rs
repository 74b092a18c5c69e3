//! A table of a few typed columns written as one Parquet file (one row
//! group), through the parquet crate's column writers: numbers, strings,
//! and lists of floats or strings as Parquet's standard three-level LIST,
//! which pyarrow and LeRobot read as list columns (of nullable elements,
//! as the Hugging Face writers declare them).

use std::fs::File;
use std::path::Path;
use std::sync::Arc;

use parquet::basic::{LogicalType, Repetition, Type as Physical};
use parquet::data_type::{ByteArray, ByteArrayType, DoubleType, FloatType, Int64Type};
use parquet::file::properties::WriterProperties;
use parquet::file::writer::SerializedFileWriter;
use parquet::schema::types::{Type, TypePtr};

use crate::DatasetError;

/// One column's values, a row each.
#[derive(Clone, Debug)]
pub enum Column {
    /// 32-bit floats.
    F32(Vec<f32>),
    /// 64-bit floats.
    F64(Vec<f64>),
    /// 64-bit integers.
    I64(Vec<i64>),
    /// UTF-8 text.
    Text(Vec<String>),
    /// A list of 32-bit floats per row.
    F32List(Vec<Vec<f32>>),
    /// A list of texts per row.
    TextList(Vec<Vec<String>>),
}

impl Column {
    fn rows(&self) -> usize {
        match self {
            Self::F32(v) => v.len(),
            Self::F64(v) => v.len(),
            Self::I64(v) => v.len(),
            Self::Text(v) => v.len(),
            Self::F32List(v) => v.len(),
            Self::TextList(v) => v.len(),
        }
    }

    fn field(&self, name: &str) -> Result<TypePtr, parquet::errors::ParquetError> {
        let primitive = |name: &str, physical, logical: Option<LogicalType>, repetition| {
            Type::primitive_type_builder(name, physical)
                .with_repetition(repetition)
                .with_logical_type(logical)
                .build()
                .map(Arc::new)
        };
        let list = |element: TypePtr| -> Result<TypePtr, parquet::errors::ParquetError> {
            let repeated = Type::group_type_builder("list")
                .with_repetition(Repetition::REPEATED)
                .with_fields(vec![element])
                .build()?;
            Type::group_type_builder(name)
                .with_repetition(Repetition::REQUIRED)
                .with_logical_type(Some(LogicalType::List))
                .with_fields(vec![Arc::new(repeated)])
                .build()
                .map(Arc::new)
        };
        let text = Some(LogicalType::String);
        match self {
            Self::F32(_) => primitive(name, Physical::FLOAT, None, Repetition::REQUIRED),
            Self::F64(_) => primitive(name, Physical::DOUBLE, None, Repetition::REQUIRED),
            Self::I64(_) => primitive(name, Physical::INT64, None, Repetition::REQUIRED),
            Self::Text(_) => primitive(name, Physical::BYTE_ARRAY, text, Repetition::REQUIRED),
            // Elements may be null, as the Hugging Face writers declare them.
            Self::F32List(_) => list(primitive(
                "element",
                Physical::FLOAT,
                None,
                Repetition::OPTIONAL,
            )?),
            Self::TextList(_) => list(primitive(
                "element",
                Physical::BYTE_ARRAY,
                text,
                Repetition::OPTIONAL,
            )?),
        }
    }
}

/// Levels of a list column of optional elements: per element, whether it
/// starts its row (0) or continues it (1), each present (definition level
/// 2); an empty row is one entry of level 0.
fn list_levels<T>(rows: &[Vec<T>]) -> (Vec<i16>, Vec<i16>) {
    let mut defs = Vec::new();
    let mut reps = Vec::new();
    for row in rows {
        if row.is_empty() {
            defs.push(0);
            reps.push(0);
        }
        for k in 0..row.len() {
            defs.push(2);
            reps.push(i16::from(k > 0));
        }
    }
    (defs, reps)
}

/// Writes `columns` (name, values; all of as many rows) to `path`.
pub fn write_table(path: &Path, columns: &[(&str, Column)]) -> Result<(), DatasetError> {
    let rows = columns.first().map_or(0, |(_, c)| c.rows());
    if let Some((name, _)) = columns.iter().find(|(_, c)| c.rows() != rows) {
        return Err(DatasetError::Internal(format!(
            "{}: column {name} has another number of rows",
            path.display()
        )));
    }
    let io = |e: parquet::errors::ParquetError| DatasetError::Parquet {
        path: path.to_path_buf(),
        message: e.to_string(),
    };
    let fields = columns
        .iter()
        .map(|(name, c)| c.field(name))
        .collect::<Result<Vec<_>, _>>()
        .map_err(io)?;
    let schema = Type::group_type_builder("schema")
        .with_fields(fields)
        .build()
        .map_err(io)?;
    if let Some(dir) = path.parent() {
        std::fs::create_dir_all(dir).map_err(|e| DatasetError::io(dir, e))?;
    }
    let file = File::create(path).map_err(|e| DatasetError::io(path, e))?;
    let properties = WriterProperties::builder()
        .set_created_by(concat!("physical-agent ", env!("CARGO_PKG_VERSION")).into())
        .build();
    let mut writer =
        SerializedFileWriter::new(file, Arc::new(schema), Arc::new(properties)).map_err(io)?;
    let mut group = writer.next_row_group().map_err(io)?;
    for (_, column) in columns {
        let mut w = group
            .next_column()
            .map_err(io)?
            .ok_or_else(|| DatasetError::Internal("fewer Parquet columns than fields".into()))?;
        match column {
            Column::F32(v) => w.typed::<FloatType>().write_batch(v, None, None),
            Column::F64(v) => w.typed::<DoubleType>().write_batch(v, None, None),
            Column::I64(v) => w.typed::<Int64Type>().write_batch(v, None, None),
            Column::Text(v) => {
                let bytes: Vec<ByteArray> = v.iter().map(|s| ByteArray::from(s.as_str())).collect();
                w.typed::<ByteArrayType>().write_batch(&bytes, None, None)
            }
            Column::F32List(rows) => {
                let (defs, reps) = list_levels(rows);
                let values: Vec<f32> = rows.iter().flatten().copied().collect();
                w.typed::<FloatType>()
                    .write_batch(&values, Some(&defs), Some(&reps))
            }
            Column::TextList(rows) => {
                let (defs, reps) = list_levels(rows);
                let values: Vec<ByteArray> = rows
                    .iter()
                    .flatten()
                    .map(|s| ByteArray::from(s.as_str()))
                    .collect();
                w.typed::<ByteArrayType>()
                    .write_batch(&values, Some(&defs), Some(&reps))
            }
        }
        .map_err(io)?;
        w.close().map_err(io)?;
    }
    group.close().map_err(io)?;
    writer.close().map_err(io)?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn list_levels_mark_row_starts_and_empty_rows() {
        let (defs, reps) = list_levels(&[vec![1.0, 2.0], vec![], vec![3.0]]);
        assert_eq!(defs, [2, 2, 0, 2]);
        assert_eq!(reps, [0, 1, 0, 0]);
    }

    #[test]
    fn columns_of_other_lengths_are_refused() {
        let dir = tempfile::tempdir().unwrap();
        let e = write_table(
            &dir.path().join("t.parquet"),
            &[
                ("a", Column::I64(vec![1, 2])),
                ("b", Column::F32(vec![1.0])),
            ],
        )
        .unwrap_err();
        assert!(e.to_string().contains("column b"), "{e}");
    }
}
