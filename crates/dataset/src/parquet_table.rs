//! A table of a few typed columns written as one Parquet file (one row
//! group), through the parquet crate's column writers: numbers, strings,
//! and lists of floats or strings as Parquet's standard three-level LIST,
//! which pyarrow and LeRobot read as list columns (of nullable elements,
//! as the Hugging Face writers declare them). A table may name one of its
//! columns the pandas index ([`write_indexed_table`]), as pandas'
//! `DataFrame.to_parquet` does, so that `pandas.read_parquet` gives it back
//! as the DataFrame's index.

use std::fs::File;
use std::path::Path;
use std::sync::Arc;

use parquet::basic::{LogicalType, Repetition, Type as Physical};
use parquet::data_type::{ByteArray, ByteArrayType, DoubleType, FloatType, Int64Type};
use parquet::file::metadata::KeyValue;
use parquet::file::properties::WriterProperties;
use parquet::file::writer::SerializedFileWriter;
use parquet::schema::types::{Type, TypePtr};

use serde_json::{json, Value};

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

    /// The column's `pandas_type` and `numpy_type`, as pyarrow names them
    /// in the `pandas` metadata.
    fn pandas_types(&self) -> (&'static str, &'static str) {
        match self {
            Self::F32(_) => ("float32", "float32"),
            Self::F64(_) => ("float64", "float64"),
            Self::I64(_) => ("int64", "int64"),
            Self::Text(_) => ("unicode", "object"),
            Self::F32List(_) => ("list[float32]", "object"),
            Self::TextList(_) => ("list[unicode]", "object"),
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
    write(path, columns, None)
}

/// Writes `columns` to `path` as pandas writes a DataFrame whose index is
/// the column `index` (a named index): the index column last, and the
/// `pandas` key of the file's metadata saying which column it is.
pub fn write_indexed_table(
    path: &Path,
    columns: &[(&str, Column)],
    index: &str,
) -> Result<(), DatasetError> {
    let (Some(at), true) = (
        columns.iter().position(|(name, _)| *name == index),
        columns.len() > 1,
    ) else {
        return Err(DatasetError::Internal(format!(
            "{}: the index {index} is not one of several columns",
            path.display()
        )));
    };
    let mut ordered: Vec<(&str, Column)> = columns.to_vec();
    let last = ordered.remove(at);
    ordered.push(last);
    let metadata = pandas_metadata(&ordered, index);
    write(path, &ordered, Some(metadata))
}

/// The `pandas` metadata of a table whose column `index` is the index.
fn pandas_metadata(columns: &[(&str, Column)], index: &str) -> String {
    let column = |name: &str, c: &Column| {
        let (pandas_type, numpy_type) = c.pandas_types();
        json!({
            "name": name,
            "field_name": name,
            "pandas_type": pandas_type,
            "numpy_type": numpy_type,
            "metadata": Value::Null,
        })
    };
    json!({
        "index_columns": [index],
        "column_indexes": [{
            "name": Value::Null,
            "field_name": Value::Null,
            "pandas_type": "unicode",
            "numpy_type": "object",
            "metadata": {"encoding": "UTF-8"},
        }],
        "columns": columns.iter().map(|(n, c)| column(n, c)).collect::<Vec<_>>(),
        "attributes": {},
        "creator": {"library": "physical-agent", "version": env!("CARGO_PKG_VERSION")},
        // The layout of pandas 2.2 (the oldest LeRobot 0.7 takes), which
        // later pandas read too.
        "pandas_version": "2.2.3",
    })
    .to_string()
}

fn write(
    path: &Path,
    columns: &[(&str, Column)],
    pandas: Option<String>,
) -> Result<(), DatasetError> {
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
        .set_key_value_metadata(pandas.map(|p| vec![KeyValue::new("pandas".into(), p)]))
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

    #[test]
    fn an_indexed_table_puts_its_index_last_and_names_it_in_the_pandas_metadata() {
        use parquet::file::reader::{FileReader, SerializedFileReader};
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("t.parquet");
        let columns = [
            ("task", Column::Text(vec!["push".into(), "pick".into()])),
            ("task_index", Column::I64(vec![0, 1])),
        ];
        write_indexed_table(&path, &columns, "task").unwrap();
        let reader = SerializedFileReader::new(File::open(&path).unwrap()).unwrap();
        let meta = reader.metadata().file_metadata();
        let names: Vec<&str> = meta
            .schema()
            .get_fields()
            .iter()
            .map(|f| f.name())
            .collect();
        assert_eq!(names, ["task_index", "task"]);
        let pandas = meta
            .key_value_metadata()
            .and_then(|kv| kv.iter().find(|kv| kv.key == "pandas"))
            .and_then(|kv| kv.value.clone())
            .unwrap();
        let m: Value = serde_json::from_str(&pandas).unwrap();
        assert_eq!(m["index_columns"], json!(["task"]));
        assert_eq!(m["columns"][0]["numpy_type"], "int64");
        assert_eq!(m["columns"][1]["name"], "task");
        assert_eq!(m["columns"][1]["pandas_type"], "unicode");
        let e = write_indexed_table(&dir.path().join("u.parquet"), &columns, "other").unwrap_err();
        assert!(e.to_string().contains("other"), "{e}");
    }
}
