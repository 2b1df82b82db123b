//! Spreadsheet workbooks (`.xlsx`, `.xlsm`, `.xlsb`, `.xls`, `.ods`) read
//! with `calamine`: one sheet (`--sheet`, else the first) becomes a table
//! and goes through the same reader as a historian CSV export (time column,
//! formats and zone, status texts, units in headers; docs/historian.md).
//!
//! Cells keep their type: a column of numbers (and empty cells) is numeric;
//! a column that also holds text (status strings such as `I/O Timeout`, or
//! Excel's error values `#N/A`, `#VALUE!`) is read as text, each number
//! written back exactly. Date cells are Excel serial days (wall-clock time,
//! placed by `--timezone`). Rows in messages are the sheet's own row
//! numbers.

use std::path::Path;

use calamine::{Data, Reader, open_workbook_auto};
use polars::prelude::*;

use super::{RawLog, ReadOptions, table};
use crate::error::{Error, Result};

/// Read the chosen sheet of a workbook.
pub fn read(path: &Path, opts: &ReadOptions) -> Result<RawLog> {
    let mut wb = open_workbook_auto(path).map_err(|e| Error::BadTable {
        detail: format!("not a readable workbook ({e})"),
        hint: "save it again from the spreadsheet program, or export the sheet as CSV".into(),
    })?;
    let sheets = wb.sheet_names();
    let sheet = match &opts.sheet {
        Some(s) => sheets.iter().find(|n| n.eq_ignore_ascii_case(s)).cloned().ok_or_else(|| Error::BadTable {
            detail: format!("no sheet '{s}' (sheets: {})", sheets.join(", ")),
            hint: "pass --sheet with one of them".into(),
        })?,
        None => sheets
            .first()
            .cloned()
            .ok_or_else(|| Error::BadTable { detail: "the workbook has no sheet".into(), hint: "pass a workbook with a table".into() })?,
    };
    let range = wb.worksheet_range(&sheet).map_err(|e| Error::BadTable {
        detail: format!("sheet '{sheet}' cannot be read ({e})"),
        hint: "export the sheet as CSV from the spreadsheet program".into(),
    })?;
    let (row0, col0) = range.start().unwrap_or((0, 0));
    let mut rows = range.rows();
    let header = rows.next().ok_or_else(|| Error::BadTable {
        detail: format!("sheet '{sheet}' is empty"),
        hint: if sheets.len() > 1 {
            format!("pass --sheet with another sheet ({})", sheets.join(", "))
        } else {
            "pass a sheet with a header row".into()
        },
    })?;
    let names: Vec<String> = header
        .iter()
        .enumerate()
        .map(|(i, c)| match c {
            Data::Empty => format!("column {}", column_letters(col0 as usize + i)),
            c => text(c).unwrap_or_default().trim().to_string(),
        })
        .collect();
    let body: Vec<&[Data]> = rows.collect();
    let mut columns = Vec::with_capacity(names.len());
    for (i, name) in names.iter().enumerate() {
        let cells = body.iter().map(|r| r.get(i).unwrap_or(&Data::Empty));
        let numeric = cells.clone().all(|c| matches!(c, Data::Empty | Data::Int(_) | Data::Float(_) | Data::DateTime(_)));
        let col = if numeric {
            let v: Vec<Option<f64>> = cells.map(number).collect();
            Column::new(name.as_str().into(), v)
        } else {
            let v: Vec<Option<String>> = cells.map(text).collect();
            Column::new(name.as_str().into(), v)
        };
        columns.push(col);
    }
    let df = DataFrame::new(body.len(), columns).map_err(|e| Error::BadTable {
        detail: format!("sheet '{sheet}': {e}"),
        hint: "give every column a distinct header in the first row".into(),
    })?;
    table::read_frame(df, opts, "workbook", row0 as usize + 2)
}

fn number(c: &Data) -> Option<f64> {
    match c {
        Data::Int(v) => Some(*v as f64),
        Data::Float(v) => Some(*v),
        Data::DateTime(d) => Some(d.as_f64()),
        _ => None,
    }
}

fn text(c: &Data) -> Option<String> {
    match c {
        Data::Empty => None,
        Data::String(s) | Data::DateTimeIso(s) | Data::DurationIso(s) => Some(s.clone()),
        Data::Int(v) => Some(v.to_string()),
        Data::Float(v) => Some(v.to_string()),
        Data::DateTime(d) => Some(d.as_f64().to_string()),
        Data::Bool(b) => Some(if *b { "1" } else { "0" }.to_string()),
        Data::Error(e) => Some(e.to_string()),
    }
}

/// Spreadsheet column letters of a 0-based index (0 → A, 26 → AA).
fn column_letters(mut i: usize) -> String {
    let mut s = Vec::new();
    loop {
        s.push(b'A' + (i % 26) as u8);
        if i < 26 {
            break;
        }
        i = i / 26 - 1;
    }
    s.reverse();
    String::from_utf8(s).expect("ASCII")
}

#[cfg(test)]
mod tests {
    #[test]
    fn column_letters() {
        assert_eq!(super::column_letters(0), "A");
        assert_eq!(super::column_letters(25), "Z");
        assert_eq!(super::column_letters(26), "AA");
        assert_eq!(super::column_letters(701), "ZZ");
        assert_eq!(super::column_letters(702), "AAA");
    }
}
