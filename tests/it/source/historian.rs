//! Historian exports written the way PI, IP.21 and Excel write them, read
//! to the expected samples, qualities, units and UTC times.

use forensics::frame::{Quality, RawLog, TagSeries};
use forensics::source::historian::parse_timezone;
use forensics::source::{self, ReadOptions};

use crate::common::tmp;

const S: i64 = 1_000_000_000;
/// 2026-03-01T07:00:00Z, which is 08:00 in Berlin (CET, +01:00).
const T0: i64 = 1_772_348_400 * S;

fn read(name: &str, text: &str, opts: &ReadOptions) -> RawLog {
    let d = tmp();
    let p = d.path().join(name);
    std::fs::write(&p, text).unwrap();
    source::read(&p, opts).unwrap_or_else(|e| panic!("{e}"))
}

fn berlin() -> ReadOptions {
    let mut o = ReadOptions::default();
    o.timezone = Some(parse_timezone("Europe/Berlin").unwrap());
    o
}

fn tag<'a>(log: &'a RawLog, name: &str) -> &'a TagSeries {
    log.series.iter().find(|s| s.tag == name).unwrap_or_else(|| panic!("no {name} in {:?}", log.tags()))
}

#[test]
fn pi_datalink_csv_with_units_status_texts_and_local_times() {
    // PI DataLink: dd-Mon-yy times in plant local time, units in brackets,
    // status texts where the archive had no good value.
    let text = "Timestamp,FIC101.PV [m3/h],TI102.PV (degC)\r\n\
        01-Mar-26 08:00:00,12.5,80.1\r\n\
        01-Mar-26 08:00:10,I/O Timeout,80.2\r\n\
        01-Mar-26 08:00:20,12.7,Shutdown\r\n\
        01-Mar-26 08:00:30.5,12.8,80.4\r\n";
    let log = read("pi.csv", text, &berlin());
    let f = tag(&log, "FIC101.PV");
    assert_eq!(f.unit.as_deref(), Some("m3/h"));
    assert_eq!(f.t_ns, [T0, T0 + 10 * S, T0 + 20 * S, T0 + 30 * S + S / 2]);
    assert_eq!(f.quality, [Quality::Good, Quality::Bad, Quality::Good, Quality::Good]);
    assert_eq!(f.label(1), "I/O Timeout");
    assert!(f.value[1].is_nan() && f.value[3] == 12.8);
    let t = tag(&log, "TI102.PV");
    assert_eq!(t.unit.as_deref(), Some("degC"));
    assert_eq!(t.status_counts(), [("Shutdown", 1)]);
    let time = log.source.time.as_ref().unwrap();
    assert_eq!((time.column.as_str(), time.format.as_str(), time.naive), ("Timestamp", "dd-Mon-yy HH:MM:SS (PI)", true));
    assert!(log.source.notes.is_empty(), "{:?}", log.source.notes);
}

#[test]
fn ip21_long_export_with_offsets_and_a_status_column() {
    // IP.21 (Aspen SQLplus / Process Explorer): one row per sample, times
    // with their UTC offset, a status column and status texts as values.
    let text = "NAME,TS,VALUE,STATUS\n\
        FIC101.PV,2026-03-01 08:00:00.000+01:00,12.5,Good\n\
        FIC101.PV,2026-03-01 08:00:10.000+01:00,Comm Fail,Bad\n\
        FIC101.PV,2026-03-01 08:00:20.000+01:00,12.7,Good\n\
        LI200.PV,2026-03-01 07:00:00Z,45.0,Good\n\
        LI200.PV,2026-03-01 07:00:10Z,45.5,Uncertain\n";
    // The zone does not move times that carry an offset.
    let log = read("ip21.csv", text, &berlin());
    let f = tag(&log, "FIC101.PV");
    assert_eq!(f.t_ns, [T0, T0 + 10 * S, T0 + 20 * S]);
    assert_eq!(f.quality, [Quality::Good, Quality::Bad, Quality::Good]);
    assert_eq!(f.label(1), "Comm Fail");
    let l = tag(&log, "LI200.PV");
    assert_eq!(l.t_ns, [T0, T0 + 10 * S]);
    assert_eq!(l.quality, [Quality::Good, Quality::Uncertain]);
    let time = log.source.time.as_ref().unwrap();
    assert!(time.offsets && !time.naive, "{time:?}");
    assert_eq!(log.source.layout, "long");
}

#[test]
fn european_excel_csv_semicolons_and_decimal_commas() {
    // Excel with German regional settings: BOM, ';', decimal commas,
    // dd.mm.yyyy times, a column name of its own.
    let text = "\u{feff}Zeitstempel;FIC101.PV [m3/h];LI200.PV [%]\r\n\
        01.03.2026 08:00:00;12,5;45\r\n\
        01.03.2026 08:00:10;-0,25;Bad\r\n\
        01.03.2026 08:00:20;1,0e1;46,5\r\n";
    let log = read("de.csv", text, &berlin());
    let f = tag(&log, "FIC101.PV");
    assert_eq!(f.value, [12.5, -0.25, 10.0]);
    assert_eq!(f.t_ns, [T0, T0 + 10 * S, T0 + 20 * S]);
    let l = tag(&log, "LI200.PV");
    assert_eq!(l.unit.as_deref(), Some("%"));
    assert_eq!(l.quality, [Quality::Good, Quality::Bad, Quality::Good]);
    assert_eq!(l.value[2], 46.5);
}

#[test]
fn us_times_and_unix_milliseconds() {
    let text = "Date Time,A\n3/1/2026 7:00:00 AM,1\n3/1/2026 1:00:00 PM,2\n";
    let log = read("us.csv", text, &ReadOptions::default());
    assert_eq!(tag(&log, "A").t_ns, [T0, T0 + 6 * 3600 * S]);
    assert_eq!(log.source.notes.len(), 1, "naive times read as UTC are said so: {:?}", log.source.notes);
    let text = format!("ts,A\n{},1\n{},2\n", T0 / 1_000_000, T0 / 1_000_000 + 250);
    let log = read("ms.csv", &text, &ReadOptions::default());
    assert_eq!(tag(&log, "A").t_ns, [T0, T0 + 250_000_000]);
}

#[test]
fn given_time_column_and_format() {
    let mut o = ReadOptions::default();
    o.time_column = Some("WHEN".into());
    o.time_format = Some("%d/%m/%Y %H:%M".into());
    let log = read("given.csv", "When,Shift,A\n01/03/2026 07:00,1,5\n01/03/2026 07:01,1,6\n", &o);
    assert_eq!(tag(&log, "A").t_ns, [T0, T0 + 60 * S]);
    assert_eq!(log.tags(), ["A", "Shift"]);
}

/// A wide CSV of one tag at the given wall-clock times.
fn local_rows(dates: &[&str]) -> String {
    let mut s = String::from("Timestamp,A\n");
    for (i, d) in dates.iter().enumerate() {
        s.push_str(&format!("{d},{i}\n"));
    }
    s
}

#[test]
fn clocks_going_back_the_repeated_hour_is_placed_by_order() {
    // 25 Oct 2026: 03:00 CEST becomes 02:00 CET; the hour 02:00–03:00 is
    // written twice.
    let walls = ["01:30", "01:45", "02:00", "02:15", "02:30", "02:45", "02:00", "02:15", "02:30", "02:45", "03:00", "03:15"];
    let dates: Vec<String> = walls.iter().map(|w| format!("2026-10-25 {w}:00")).collect();
    let log = read("back.csv", &local_rows(&dates.iter().map(String::as_str).collect::<Vec<_>>()), &berlin());
    let a = tag(&log, "A");
    // 01:30 CEST is 23:30 UTC the day before; then every 15 min, no repeat.
    let start = 1_792_884_600 * S;
    let want: Vec<i64> = (0..12).map(|k| start + k * 900 * S).collect();
    assert_eq!(a.t_ns, want);
    let dst = &log.source.time.as_ref().unwrap().dst;
    assert_eq!(dst.len(), 1);
    assert_eq!((dst[0].at.as_str(), dst[0].repeated), ("2026-10-25T01:00:00Z", 8));
    assert!(log.source.notes.iter().any(|n| n.contains("clocks go back at 2026-10-25T01:00:00Z")), "{:?}", log.source.notes);
}

#[test]
fn clocks_going_forward_leave_no_hole_and_impossible_times_are_said() {
    // 29 Mar 2026: 02:00 CET becomes 03:00 CEST. A historian writing wall
    // time jumps from 01:45 to 03:00; a clock that did not jump writes 02:xx.
    let log = read(
        "fwd.csv",
        &local_rows(&["2026-03-29 01:30:00", "2026-03-29 01:45:00", "2026-03-29 03:00:00", "2026-03-29 03:15:00"]),
        &berlin(),
    );
    let t = &tag(&log, "A").t_ns;
    assert_eq!(t.windows(2).map(|w| (w[1] - w[0]) / S).collect::<Vec<_>>(), [900, 900, 900]);
    let dst = &log.source.time.as_ref().unwrap().dst;
    assert_eq!((dst.len(), dst[0].nonexistent), (1, 0));
    let log = read("gap.csv", &local_rows(&["2026-03-29 01:45:00", "2026-03-29 02:15:00"]), &berlin());
    let dst = &log.source.time.as_ref().unwrap().dst;
    assert_eq!(dst[0].nonexistent, 1);
    let t = &tag(&log, "A").t_ns;
    assert_eq!((t[1] - t[0]) / S, 1800, "02:15 read with the winter offset");
}

/// openpyxl writes an .xlsx as Excel does: real date cells in plant local
/// time, numbers, a status text and an error value in value cells, units in
/// headers, two sheets. `--sheet` picks one; an unknown sheet is refused
/// naming the sheets; rows in messages are the sheet's rows.
const PY_WRITE_XLSX: &str = r##"
import sys, datetime, openpyxl
wb = openpyxl.Workbook()
ws = wb.active
ws.title = "Notes"
ws.append(["exported by DataLink"])
data = wb.create_sheet("Data")
data.append(["Timestamp", "FIC101.PV [m3/h]", "TI102.PV (degC)"])
t0 = datetime.datetime(2026, 3, 1, 8, 0, 0)
rows = [(12.5, 80.1), ("I/O Timeout", 80.2), (12.7, "#N/A"), (12.8, 80.4)]
for i, (a, b) in enumerate(rows):
    data.append([t0 + datetime.timedelta(seconds=10 * i), a, b])
bad = wb.create_sheet("Bad")
bad.append(["Timestamp", "X"])
bad.append([t0, 1.0])
bad.append([t0 + datetime.timedelta(seconds=10), "Melted"])
wb.save(sys.argv[1])
"##;

#[test]
fn xlsx_workbook_sheet_with_date_cells_statuses_and_units() {
    let d = tmp();
    let p = d.path().join("export.xlsx");
    if crate::common::python(&["openpyxl"], PY_WRITE_XLSX, &[p.to_str().unwrap()]).is_none() {
        return;
    }
    let mut o = berlin();
    o.sheet = Some("data".into()); // case-insensitive
    let log = source::read(&p, &o).unwrap_or_else(|e| panic!("{e}"));
    let f = tag(&log, "FIC101.PV");
    assert_eq!(f.unit.as_deref(), Some("m3/h"));
    assert_eq!(f.t_ns, [T0, T0 + 10 * S, T0 + 20 * S, T0 + 30 * S]);
    assert_eq!(f.quality, [Quality::Good, Quality::Bad, Quality::Good, Quality::Good]);
    assert_eq!(f.label(1), "I/O Timeout");
    assert_eq!(f.value[0], 12.5);
    let t = tag(&log, "TI102.PV");
    assert_eq!(t.unit.as_deref(), Some("degC"));
    assert_eq!(t.quality[2], Quality::Bad, "{:?}", t.status_counts());
    assert_eq!(t.label(2), "#N/A", "openpyxl writes it as an error cell");
    assert_eq!(t.value[3], 80.4);
    // The first sheet has no time column: the message names the columns.
    let first = source::read(&p, &berlin()).unwrap_err().to_string();
    assert!(first.contains("exported by DataLink"), "{first}");
    // An unknown sheet names those there are.
    o.sheet = Some("Dta".into());
    let e = source::read(&p, &o).unwrap_err().to_string();
    assert!(e.contains("no sheet 'Dta'") && e.contains("Notes, Data, Bad"), "{e}");
    // An unknown status names its sheet row (row 3: header in row 1).
    o.sheet = Some("Bad".into());
    let e = source::read(&p, &o).unwrap_err().to_string();
    assert!(e.contains("Melted") && e.contains("row 3"), "{e}");
}

/// `rows` lines of a wide CSV at 1 s from 2026-03-01T07:00:00Z, times with
/// an offset, two tags; `cell(k)` overrides FIC101's text on line k + 2.
fn long_wide_csv(rows: usize, cell: impl Fn(usize) -> Option<String>) -> String {
    let mut text = String::from("timestamp,FIC101.PV,TI102.PV\n");
    for k in 0..rows {
        let t =
            chrono::DateTime::from_timestamp(T0 / S + k as i64, 0).unwrap().with_timezone(&chrono::FixedOffset::east_opt(3600).unwrap());
        let v = cell(k).unwrap_or_else(|| format!("{}", k as f64 * 0.5));
        text.push_str(&format!("{},{v},{}\n", t.to_rfc3339(), 80 + k % 7));
    }
    text
}

#[test]
fn a_status_text_below_the_head_still_reads_as_a_status_and_the_rest_as_numbers() {
    // The head (first MiB, first 1 000 lines) is all numbers, so the value
    // columns are read as floats; the status text on line 50 002 refuses
    // that read, and the next keeps every sample.
    let rows = 60_000;
    let log = read("late-status.csv", &long_wide_csv(rows, |k| (k == 50_000).then(|| "I/O Timeout".into())), &ReadOptions::default());
    let f = tag(&log, "FIC101.PV");
    assert_eq!(f.len(), rows);
    assert_eq!(f.t_ns[0], T0);
    assert_eq!(f.t_ns[rows - 1], T0 + (rows as i64 - 1) * S);
    assert_eq!(f.label(50_000), "I/O Timeout");
    assert_eq!(f.quality[50_000], Quality::Bad);
    assert_eq!(f.status_counts(), [("I/O Timeout", 1)]);
    assert_eq!(f.value[49_999], 49_999.0 * 0.5);
    let t = tag(&log, "TI102.PV");
    assert!(t.status.is_empty() && t.quality.iter().all(|&q| q == Quality::Good));
    assert_eq!(t.value[6], 86.0);
    // An unknown text there is refused naming its line.
    let d = tmp();
    let p = d.path().join("late-bad.csv");
    std::fs::write(&p, long_wide_csv(rows, |k| (k == 50_000).then(|| "Melted".into()))).unwrap();
    let e = source::read(&p, &ReadOptions::default()).unwrap_err().to_string();
    assert!(e.contains("Melted") && e.contains("line 50002") && e.contains("FIC101.PV"), "{e}");
    // So is a NaN there, which polars would read as a number.
    std::fs::write(&p, long_wide_csv(rows, |k| (k == 50_000).then(|| "NaN".into()))).unwrap();
    let e = source::read(&p, &ReadOptions::default()).unwrap_err().to_string();
    assert!(e.contains("NaN") && e.contains("line 50002") && e.contains("FIC101.PV"), "{e}");
}

#[test]
fn a_bad_time_among_many_names_its_line_and_blank_times_are_refused() {
    // Times with an offset are read in parallel blocks; one that does not
    // read sends the column back to the serial reader, which names its line.
    let rows = 200_000;
    let mut text = long_wide_csv(rows, |_| None);
    let line = 150_000; // file line 150 002
    let start: usize = text.split_inclusive('\n').take(line + 1).map(str::len).sum();
    text.replace_range(start..start + 4, "20x6");
    let d = tmp();
    let p = d.path().join("bad-time.csv");
    std::fs::write(&p, &text).unwrap();
    let e = source::read(&p, &ReadOptions::default()).unwrap_err().to_string();
    assert!(e.contains("line 150002") && e.contains("20x6"), "{e}");
    // Without the bad time every row reads, in order, to UTC.
    let log = read("good-time.csv", &long_wide_csv(rows, |_| None), &ReadOptions::default());
    let f = tag(&log, "FIC101.PV");
    assert!(f.t_ns.iter().enumerate().all(|(k, &t)| t == T0 + k as i64 * S));
    assert!(log.source.time.as_ref().is_some_and(|t| t.offsets));
    // A time column of blanks only is refused in one line (it recursed).
    let p = d.path().join("blank-times.csv");
    std::fs::write(&p, "timestamp,FIC101.PV\n  ,1.0\n  ,2.0\n").unwrap();
    let e = source::read(&p, &ReadOptions::default()).unwrap_err().to_string();
    assert!(e.contains("line 2") && e.contains("time"), "{e}");
}
