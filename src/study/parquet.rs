//! Rows ↔ Parquet (arrow 58 record batches, Snappy). One file is one
//! record batch; the sweep's [`ResultsMeta`] travels in the schema's
//! metadata under `dynservo.results`, so that `sweep merge` and
//! `sweep report` need nothing but the files.

use super::row::{ResultsMeta, Row};
use super::value::{Cell, ColumnKind};
use arrow::array::{
    Array, ArrayRef, BooleanArray, BooleanBuilder, Float64Array, Float64Builder, Int64Array,
    Int64Builder, StringArray, StringBuilder, UInt32Array, UInt64Array,
};
use arrow::datatypes::{DataType, Field, Schema};
use arrow::record_batch::RecordBatch;
use parquet::arrow::arrow_reader::ParquetRecordBatchReaderBuilder;
use parquet::arrow::ArrowWriter;
use parquet::basic::Compression;
use parquet::file::properties::WriterProperties;
use std::collections::HashMap;
use std::path::Path;
use std::sync::Arc;

/// The schema-metadata key holding the [`ResultsMeta`] (JSON).
pub const META_KEY: &str = "dynservo.results";

/// The fixed columns after `case_id`, `group`, `sample`, `repeat` and the
/// swept values.
const FIXED: [(&str, DataType, bool); 15] = [
    ("law", DataType::Utf8, false),
    ("mode", DataType::Utf8, false),
    ("world", DataType::Utf8, false),
    ("status", DataType::Utf8, false),
    ("converged", DataType::Boolean, false),
    ("initial_angle_deg", DataType::Float64, true),
    ("final_angle_deg", DataType::Float64, true),
    ("iterations", DataType::UInt32, true),
    ("time_to_2deg_s", DataType::Float64, true),
    ("tau_c_s", DataType::Float64, true),
    ("degenerate_iterations", DataType::UInt32, true),
    ("max_twist_error_linear", DataType::Float64, true),
    ("max_twist_error_angular", DataType::Float64, true),
    ("wall_time_s", DataType::Float64, false),
    ("error", DataType::Utf8, true),
];

fn value_type(k: ColumnKind) -> DataType {
    match k {
        ColumnKind::Int => DataType::Int64,
        ColumnKind::Float => DataType::Float64,
        ColumnKind::Str => DataType::Utf8,
        ColumnKind::Bool => DataType::Boolean,
    }
}

/// The arrow schema of a sweep's results.
pub fn schema(meta: &ResultsMeta) -> Result<Schema, String> {
    let mut fields = vec![
        Field::new("case_id", DataType::UInt64, false),
        Field::new("group", DataType::Utf8, false),
        Field::new("sample", DataType::UInt32, false),
        Field::new("repeat", DataType::UInt32, false),
    ];
    for c in &meta.columns {
        fields.push(Field::new(&c.name, value_type(c.kind), true));
    }
    for (n, t, nullable) in &FIXED {
        fields.push(Field::new(*n, t.clone(), *nullable));
    }
    let json = serde_json::to_string(meta).map_err(|e| e.to_string())?;
    Ok(Schema::new_with_metadata(
        fields,
        HashMap::from([(META_KEY.to_string(), json)]),
    ))
}

fn f64s(rows: &[Row], f: impl Fn(&Row) -> Option<f64>) -> ArrayRef {
    Arc::new(rows.iter().map(f).collect::<Float64Array>())
}

fn u32s(rows: &[Row], f: impl Fn(&Row) -> Option<u32>) -> ArrayRef {
    Arc::new(rows.iter().map(f).collect::<UInt32Array>())
}

fn strs(rows: &[Row], f: impl Fn(&Row) -> Option<&str>) -> ArrayRef {
    Arc::new(rows.iter().map(f).collect::<StringArray>())
}

/// The rows as one record batch.
pub fn to_batch(meta: &ResultsMeta, rows: &[Row]) -> Result<RecordBatch, String> {
    let schema = Arc::new(schema(meta)?);
    let mut cols: Vec<ArrayRef> = vec![
        Arc::new(rows.iter().map(|r| r.case_id).collect::<UInt64Array>()),
        strs(rows, |r| Some(&r.group)),
        u32s(rows, |r| Some(r.sample)),
        u32s(rows, |r| Some(r.repeat)),
    ];
    for (k, c) in meta.columns.iter().enumerate() {
        let cell = |r: &Row| r.values.get(k).cloned().unwrap_or(Cell::Null);
        let a: ArrayRef = match c.kind {
            ColumnKind::Int => {
                let mut b = Int64Builder::with_capacity(rows.len());
                for r in rows {
                    b.append_option(match cell(r) {
                        Cell::Int(i) => Some(i),
                        _ => None,
                    });
                }
                Arc::new(b.finish())
            }
            ColumnKind::Float => {
                let mut b = Float64Builder::with_capacity(rows.len());
                for r in rows {
                    b.append_option(cell(r).as_f64());
                }
                Arc::new(b.finish())
            }
            ColumnKind::Bool => {
                let mut b = BooleanBuilder::with_capacity(rows.len());
                for r in rows {
                    b.append_option(match cell(r) {
                        Cell::Bool(v) => Some(v),
                        _ => None,
                    });
                }
                Arc::new(b.finish())
            }
            ColumnKind::Str => {
                let mut b = StringBuilder::new();
                for r in rows {
                    match cell(r) {
                        Cell::Null => b.append_null(),
                        v => b.append_value(v.to_string()),
                    }
                }
                Arc::new(b.finish())
            }
        };
        cols.push(a);
    }
    cols.extend([
        strs(rows, |r| Some(&r.law)),
        strs(rows, |r| Some(&r.mode)),
        strs(rows, |r| Some(&r.world)),
        strs(rows, |r| Some(&r.status)),
        Arc::new(
            rows.iter()
                .map(|r| Some(r.converged))
                .collect::<BooleanArray>(),
        ) as ArrayRef,
        f64s(rows, |r| r.initial_angle_deg),
        f64s(rows, |r| r.final_angle_deg),
        u32s(rows, |r| r.iterations),
        f64s(rows, |r| r.time_to_2deg_s),
        f64s(rows, |r| r.tau_c_s),
        u32s(rows, |r| r.degenerate_iterations),
        f64s(rows, |r| r.max_twist_error_linear),
        f64s(rows, |r| r.max_twist_error_angular),
        f64s(rows, |r| Some(r.wall_time_s)),
        strs(rows, |r| r.error.as_deref()),
    ]);
    RecordBatch::try_new(schema, cols).map_err(|e| e.to_string())
}

/// Writes rows to a Parquet file atomically (a temporary file renamed).
pub fn write(path: &Path, meta: &ResultsMeta, rows: &[Row]) -> Result<(), String> {
    let batch = to_batch(meta, rows)?;
    let tmp = path.with_extension("parquet.tmp");
    let fail = |e: &dyn std::fmt::Display| format!("{}: {e}", path.display());
    let file = std::fs::File::create(&tmp).map_err(|e| fail(&e))?;
    let props = WriterProperties::builder()
        .set_compression(Compression::SNAPPY)
        .build();
    let mut w = ArrowWriter::try_new(file, batch.schema(), Some(props)).map_err(|e| fail(&e))?;
    w.write(&batch).map_err(|e| fail(&e))?;
    w.close().map_err(|e| fail(&e))?;
    std::fs::rename(&tmp, path).map_err(|e| fail(&e))
}

fn column<'a, T: 'static>(b: &'a RecordBatch, name: &str) -> Result<&'a T, String> {
    b.column_by_name(name)
        .and_then(|c| c.as_any().downcast_ref::<T>())
        .ok_or_else(|| format!("column `{name}` is missing or of the wrong type"))
}

fn opt<A: Array>(a: &A, i: usize) -> bool {
    a.is_valid(i)
}

/// Reads a results file: its metadata and rows.
pub fn read(path: &Path) -> Result<(ResultsMeta, Vec<Row>), String> {
    let fail = |e: &dyn std::fmt::Display| format!("{}: {e}", path.display());
    let file = std::fs::File::open(path).map_err(|e| fail(&e))?;
    let builder = ParquetRecordBatchReaderBuilder::try_new(file).map_err(|e| fail(&e))?;
    let meta: ResultsMeta = builder
        .schema()
        .metadata()
        .get(META_KEY)
        .ok_or_else(|| fail(&"not a dynservo sweep results file (no metadata)"))
        .and_then(|j| serde_json::from_str(j).map_err(|e| fail(&e)))?;
    let reader = builder.build().map_err(|e| fail(&e))?;
    let mut rows = Vec::new();
    for b in reader {
        let b = b.map_err(|e| fail(&e))?;
        read_batch(&meta, &b, &mut rows).map_err(|e| fail(&e))?;
    }
    Ok((meta, rows))
}

fn read_batch(meta: &ResultsMeta, b: &RecordBatch, rows: &mut Vec<Row>) -> Result<(), String> {
    let case = column::<UInt64Array>(b, "case_id")?;
    let group = column::<StringArray>(b, "group")?;
    let sample = column::<UInt32Array>(b, "sample")?;
    let repeat = column::<UInt32Array>(b, "repeat")?;
    let law = column::<StringArray>(b, "law")?;
    let mode = column::<StringArray>(b, "mode")?;
    let world = column::<StringArray>(b, "world")?;
    let status = column::<StringArray>(b, "status")?;
    let converged = column::<BooleanArray>(b, "converged")?;
    let f = |n: &str| column::<Float64Array>(b, n);
    let u = |n: &str| column::<UInt32Array>(b, n);
    let (ia, fa, t2, tau, tl, ta, wall) = (
        f("initial_angle_deg")?,
        f("final_angle_deg")?,
        f("time_to_2deg_s")?,
        f("tau_c_s")?,
        f("max_twist_error_linear")?,
        f("max_twist_error_angular")?,
        f("wall_time_s")?,
    );
    let (its, deg) = (u("iterations")?, u("degenerate_iterations")?);
    let error = column::<StringArray>(b, "error")?;
    let of = |a: &Float64Array, i: usize| opt(a, i).then(|| a.value(i));
    let ou = |a: &UInt32Array, i: usize| opt(a, i).then(|| a.value(i));
    let value_cols: Vec<&ArrayRef> = meta
        .columns
        .iter()
        .map(|c| {
            b.column_by_name(&c.name)
                .ok_or_else(|| format!("column `{}` is missing", c.name))
        })
        .collect::<Result<_, _>>()?;
    for i in 0..b.num_rows() {
        let mut values = Vec::with_capacity(meta.columns.len());
        for (c, a) in meta.columns.iter().zip(&value_cols) {
            if a.is_null(i) {
                values.push(Cell::Null);
                continue;
            }
            let any = a.as_any();
            let bad = || format!("column `{}` has the wrong type", c.name);
            values.push(match c.kind {
                ColumnKind::Int => {
                    Cell::Int(any.downcast_ref::<Int64Array>().ok_or_else(bad)?.value(i))
                }
                ColumnKind::Float => {
                    Cell::Float(any.downcast_ref::<Float64Array>().ok_or_else(bad)?.value(i))
                }
                ColumnKind::Bool => {
                    Cell::Bool(any.downcast_ref::<BooleanArray>().ok_or_else(bad)?.value(i))
                }
                ColumnKind::Str => Cell::Str(
                    any.downcast_ref::<StringArray>()
                        .ok_or_else(bad)?
                        .value(i)
                        .to_string(),
                ),
            });
        }
        rows.push(Row {
            case_id: case.value(i),
            group: group.value(i).to_string(),
            sample: sample.value(i),
            repeat: repeat.value(i),
            values,
            law: law.value(i).to_string(),
            mode: mode.value(i).to_string(),
            world: world.value(i).to_string(),
            status: status.value(i).to_string(),
            converged: converged.value(i),
            initial_angle_deg: of(ia, i),
            final_angle_deg: of(fa, i),
            iterations: ou(its, i),
            time_to_2deg_s: of(t2, i),
            tau_c_s: of(tau, i),
            degenerate_iterations: ou(deg, i),
            max_twist_error_linear: of(tl, i),
            max_twist_error_angular: of(ta, i),
            wall_time_s: wall.value(i),
            error: opt(error, i).then(|| error.value(i).to_string()),
        });
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::study::file::ReportConfig;
    use crate::study::value::Column;

    #[test]
    fn rows_round_trip() {
        let meta = ResultsMeta {
            sweep: "t".into(),
            description: String::new(),
            fingerprint: "00ff".into(),
            cases: 2,
            columns: vec![
                Column::new("law.lambda", ColumnKind::Float),
                Column::new("law.name", ColumnKind::Str),
                Column::new("scene.seed", ColumnKind::Int),
            ],
            report: ReportConfig::default(),
            x: "initial_angle_deg".into(),
        };
        let row = Row {
            case_id: 7,
            group: "g".into(),
            sample: 1,
            repeat: 0,
            values: vec![Cell::Float(0.1), Cell::Str("vel22".into()), Cell::Null],
            law: "vel22".into(),
            mode: "discrete".into(),
            world: "robot".into(),
            status: "converged".into(),
            converged: true,
            initial_angle_deg: Some(27.9),
            final_angle_deg: Some(0.25),
            iterations: Some(69),
            time_to_2deg_s: Some(3.1),
            tau_c_s: None,
            degenerate_iterations: Some(0),
            max_twist_error_linear: Some(1e-3),
            max_twist_error_angular: None,
            wall_time_s: 0.1,
            error: None,
        };
        let mut other = row.clone();
        other.case_id = 8;
        other.status = "error".into();
        other.error = Some("bad".into());
        other.values[2] = Cell::Int(3);
        let dir = std::env::temp_dir().join(format!("dynservo-pq-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let p = dir.join("r.parquet");
        write(&p, &meta, &[row.clone(), other.clone()]).unwrap();
        let (m, rows) = read(&p).unwrap();
        assert_eq!(m, meta);
        assert_eq!(rows, vec![row, other]);
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
