//! What historian exports (OSIsoft PI, AspenTech IP.21, Excel add-ins)
//! write that a plain table reader would refuse: the time column under
//! another name, times in the historian's own format and in plant local
//! time, status texts in value cells, units in headers, `;` separators and
//! decimal commas. The rules are listed in `docs/historian.md`.

use std::collections::BTreeMap;

use chrono::{DateTime, NaiveDateTime, Offset, TimeZone};
use chrono_tz::Tz;

use crate::error::{Error, Result};
use crate::frame::{DstShift, TimeInfo, near_names, rfc3339};

/// Names of the time column, compared case-insensitively after the header's
/// unit (`Timestamp (UTC)`) is split off; the first present wins.
pub const TIME_COLUMNS: &[&str] = &[
    "timestamp",
    "time",
    "datetime",
    "date time",
    "date_time",
    "date-time",
    "time stamp",
    "time_stamp",
    "ts",
    "date",
    "zeitstempel",
    "zeit",
];

/// Status texts historians write in value cells instead of a number
/// (compared case-insensitively, inner blanks collapsed). Such a cell is an
/// invalid sample whose quality label is the text.
pub const STATUS_TEXTS: &[&str] = &[
    "I/O Timeout",
    "Bad",
    "Bad Input",
    "Bad Output",
    "Bad Data",
    "Bad Quality",
    "Shutdown",
    "Intf Shut",
    "Comm Fail",
    "Calc Failed",
    "Calc Off",
    "Calc Timeout",
    "No Data",
    "No Sample",
    "No Good Data For Calculation",
    "No Result",
    "Scan Off",
    "Scan Timeout",
    "Configure",
    "Pt Created",
    "Over Range",
    "Under Range",
    "Out of Service",
    "Not Connected",
    "Access Denied",
    "Invalid",
    "Invalid Data",
    "Failed",
    "Error",
    "Unit Down",
    "Equip Fail",
    "Arc Off-line",
    "#N/A",
    "#VALUE!",
    "#DIV/0!",
    "#REF!",
    "#NUM!",
    "#NAME?",
    "#NULL!",
];

/// The status text `s` names, if it is one of [`STATUS_TEXTS`].
pub fn status(s: &str) -> Option<&'static str> {
    let norm: String = s.split_whitespace().collect::<Vec<_>>().join(" ");
    STATUS_TEXTS.iter().copied().find(|t| t.eq_ignore_ascii_case(&norm))
}

/// Split a header into tag and unit: `FIC101.PV [m3/h]` and
/// `FIC101.PV (m3/h)` give `FIC101.PV` and `m3/h`. A parenthesis needs a
/// blank before it, so a tag such as `f(x)` stays whole.
pub fn split_unit(header: &str) -> (String, Option<String>) {
    let h = header.trim();
    for (open, close) in [('[', ']'), ('(', ')')] {
        if let Some(body) = h.strip_suffix(close)
            && let Some(i) = body.rfind(open)
        {
            let (tag, unit) = (body[..i].trim_end(), body[i + 1..].trim());
            let blank = body[..i].ends_with(char::is_whitespace);
            if !tag.is_empty() && !unit.is_empty() && (open == '[' || blank) {
                return (tag.to_string(), Some(unit.to_string()));
            }
        }
    }
    // No unit: the header is the tag, as written (a tag may carry spaces).
    (header.to_string(), None)
}

/// The index of the time column among `names` (headers with their units
/// split off): `given` (`--time-column`, case-insensitive), else the first
/// of [`TIME_COLUMNS`] present.
pub fn find_time_column(names: &[String], given: Option<&str>) -> Result<usize> {
    let lower: Vec<String> = names.iter().map(|n| split_unit(n).0.to_lowercase()).collect();
    if let Some(g) = given {
        let gl = g.trim().to_lowercase();
        return names
            .iter()
            .position(|n| n == g)
            .or_else(|| names.iter().position(|n| n.to_lowercase() == gl))
            .or_else(|| lower.iter().position(|n| *n == gl))
            .ok_or_else(|| Error::BadTable {
                detail: format!("no column '{g}'{} (columns: {})", crate::error::suggestion(&near_names(g, names)), preview(names)),
                hint: "pass --time-column with one of the file's column names".into(),
            });
    }
    if let Some(i) = TIME_COLUMNS.iter().find_map(|t| lower.iter().position(|n| n == t)) {
        return Ok(i);
    }
    let names_near: Vec<String> = names
        .iter()
        .filter(|n| !near_names(&split_unit(n).0, &TIME_COLUMNS.iter().map(|t| t.to_string()).collect::<Vec<_>>()).is_empty())
        .cloned()
        .collect();
    Err(Error::BadTable {
        detail: format!(
            "no 'timestamp' column nor another time column by name{} (columns: {})",
            crate::error::suggestion(&names_near),
            preview(names)
        ),
        hint: "pass --time-column NAME (times as RFC 3339, a historian format, Unix seconds or Excel days)".into(),
    })
}

/// Up to eight names, quoted, for messages.
pub fn preview(names: &[String]) -> String {
    let mut s = names.iter().take(8).map(|n| format!("'{n}'")).collect::<Vec<_>>().join(", ");
    if names.len() > 8 {
        s.push_str(&format!(", … ({} in all)", names.len()));
    }
    s
}

/// A time format, detected or given.
#[derive(Debug, Clone)]
enum Kind {
    /// Text with a UTC offset (chrono format of the normalised text).
    Offset(String),
    /// Text in local (or UTC) wall-clock time, without an offset.
    Naive(String),
    /// A number since the Unix epoch: this many ns per unit.
    Unix(i64),
    /// Excel serial days (1899-12-30 = 0), wall-clock time.
    Excel,
}

/// Text formats tried in order on the first values; `%.f` reads an absent
/// fraction too. Text is normalised first: a blank between date and time in
/// ISO 8601 becomes `T`, a trailing `Z` becomes `+00:00`.
const TEXT_FORMATS: &[(&str, &str, bool)] = &[
    ("ISO 8601 with offset", "%Y-%m-%dT%H:%M:%S%.f%#z", true),
    ("ISO 8601 with offset", "%Y-%m-%dT%H:%M%#z", true),
    ("ISO 8601", "%Y-%m-%dT%H:%M:%S%.f", false),
    ("ISO 8601", "%Y-%m-%dT%H:%M", false),
    ("dd-Mon-yy HH:MM:SS (PI)", "%d-%b-%y %H:%M:%S%.f", false),
    ("dd-Mon-yyyy HH:MM:SS (PI)", "%d-%b-%Y %H:%M:%S%.f", false),
    ("M/D/YYYY h:mm:ss AM", "%m/%d/%Y %I:%M:%S%.f %p", false),
    ("M/D/YYYY h:mm AM", "%m/%d/%Y %I:%M %p", false),
    ("dd.mm.yyyy HH:MM:SS", "%d.%m.%Y %H:%M:%S%.f", false),
    ("dd.mm.yyyy HH:MM", "%d.%m.%Y %H:%M", false),
];

/// `s` read with a format parsed once (what `parse_from_str` does, without
/// parsing the format again for every time).
fn parsed(s: &str, items: &[chrono::format::Item<'static>]) -> Option<chrono::format::Parsed> {
    let mut p = chrono::format::Parsed::new();
    chrono::format::parse(&mut p, s, items.iter()).ok().map(|()| p)
}

fn normalise(s: &str) -> std::borrow::Cow<'_, str> {
    let s = s.trim();
    let b = s.as_bytes();
    let iso_blank = b.len() > 11 && b[4] == b'-' && b[7] == b'-' && b[10] == b' ';
    let zulu = s.ends_with(['Z', 'z']) && b.len() > 11;
    if !iso_blank && !zulu {
        return std::borrow::Cow::Borrowed(s);
    }
    let mut t = s.to_string();
    if iso_blank {
        t.replace_range(10..11, "T");
    }
    if zulu {
        t.pop();
        t.push_str("+00:00");
    }
    std::borrow::Cow::Owned(t)
}

/// Reads one table's time column: detects (or is given) its format, maps
/// wall-clock times through the time zone, handles the daylight-saving
/// repeat and gap, and tells what it did ([`TimeInfo`]).
#[derive(Debug)]
pub struct TimeReader {
    kind: Option<Kind>,
    /// The text format of `kind`, parsed once (not once per row).
    items: Vec<chrono::format::Item<'static>>,
    /// `kind` is the detected ISO 8601 with offset: RFC 3339 text is read
    /// by chrono's RFC 3339 parser, without normalising it first.
    rfc3339: bool,
    given: Option<String>,
    tz: Option<Tz>,
    info: TimeInfo,
    /// The previous wall-clock time of the same group (tag), and whether it
    /// was placed in the second pass of a repeated hour.
    prev: Option<(NaiveDateTime, bool)>,
    group: Option<String>,
    /// Offset changes seen, keyed by the UTC time of the first sample after.
    shifts: BTreeMap<i64, DstShift>,
    /// The previous sample's UTC time and offset (s east of UTC).
    prev_offset: Option<(i64, i32)>,
}

impl TimeReader {
    /// A reader for the column `column`, with `--time-format` and
    /// `--timezone` when given.
    pub fn new(column: &str, format: Option<&str>, tz: Option<Tz>) -> Result<TimeReader> {
        let kind = match format {
            None => None,
            Some(f) => Some(match f.trim().to_ascii_lowercase().as_str() {
                "unix" | "unix-s" | "s" => Kind::Unix(1_000_000_000),
                "unix-ms" | "ms" => Kind::Unix(1_000_000),
                "unix-us" | "us" => Kind::Unix(1_000),
                "unix-ns" | "ns" => Kind::Unix(1),
                "excel" => Kind::Excel,
                _ if f.contains("%z") || f.contains("%:z") || f.contains("%#z") => Kind::Offset(f.to_string()),
                _ if f.contains('%') => Kind::Naive(f.to_string()),
                _ => {
                    return Err(Error::BadOption {
                        option: "time_format",
                        detail: format!(
                            "'{f}' is neither a strftime format (e.g. '%d/%m/%Y %H:%M:%S') nor unix-s, unix-ms, unix-us, unix-ns or excel"
                        ),
                    });
                }
            }),
        };
        let mut reader = TimeReader {
            given: format.map(str::to_string),
            kind: None,
            items: Vec::new(),
            rfc3339: false,
            tz,
            info: TimeInfo {
                column: column.to_string(),
                format: format.unwrap_or_default().to_string(),
                timezone: tz.map(|z| z.name().to_string()),
                ..Default::default()
            },
            prev: None,
            group: None,
            shifts: BTreeMap::new(),
            prev_offset: None,
        };
        if let Some(kind) = kind {
            reader.set_kind(kind, false)?;
        }
        Ok(reader)
    }

    fn set_kind(&mut self, kind: Kind, rfc3339: bool) -> Result<()> {
        self.items = match &kind {
            Kind::Offset(f) | Kind::Naive(f) => chrono::format::StrftimeItems::new(f)
                .parse_to_owned()
                .map_err(|_| Error::BadOption { option: "time_format", detail: format!("'{f}' is not a valid strftime format") })?,
            _ => Vec::new(),
        };
        self.rfc3339 = rfc3339;
        self.kind = Some(kind);
        Ok(())
    }

    /// Detect the format of text times from the first values (every one
    /// of them must parse), unless one was given.
    pub fn detect_text<'a>(&mut self, first: impl Iterator<Item = &'a str>) -> Result<()> {
        if self.kind.is_some() {
            return Ok(());
        }
        let sample: Vec<&str> = first.map(str::trim).filter(|s| !s.is_empty()).take(20).collect();
        let Some(&v) = sample.first() else { return Ok(()) };
        if let Ok(x) = v.replace(',', ".").parse::<f64>() {
            let integral = !v.contains(['.', ',', 'e', 'E']);
            return self.detect_number(x, integral);
        }
        let parses = |fmt: &str, offset: bool, s: &str| {
            let s = normalise(s);
            if offset { DateTime::parse_from_str(&s, fmt).is_ok() } else { NaiveDateTime::parse_from_str(&s, fmt).is_ok() }
        };
        // The first format that reads all the first times, else the first
        // that reads the first one (a later bad time is then refused naming
        // its line).
        let found = TEXT_FORMATS
            .iter()
            .find(|(_, f, o)| sample.iter().all(|s| parses(f, *o, s)))
            .or_else(|| TEXT_FORMATS.iter().find(|(_, f, o)| parses(f, *o, v)));
        if let Some(&(name, fmt, offset)) = found {
            self.info.format = name.to_string();
            let kind = if offset { Kind::Offset(fmt.into()) } else { Kind::Naive(fmt.into()) };
            return self.set_kind(kind, fmt == TEXT_FORMATS[0].1);
        }
        Err(Error::BadTable {
            detail: format!("time column '{}': '{v}' is in no time format known to the reader", self.info.column),
            hint: "pass --time-format with a strftime format such as '%d/%m/%Y %H:%M:%S' (docs/historian.md lists the detected ones)"
                .into(),
        })
    }

    /// Detect the unit of numeric times from the first value: Excel serial
    /// days (10 000 to 1 000 000, 1927–4637), Unix seconds, milliseconds,
    /// microseconds or nanoseconds by magnitude; integers below 10⁸ are
    /// nanoseconds (the plain int64 contract).
    pub fn detect_number(&mut self, x: f64, integral: bool) -> Result<()> {
        if self.kind.is_some() {
            return Ok(());
        }
        let a = x.abs();
        let (kind, name) = match a {
            _ if (1e4..1e6).contains(&a) => (Kind::Excel, "Excel serial days"),
            _ if (1e8..1e11).contains(&a) => (Kind::Unix(1_000_000_000), "Unix seconds"),
            _ if (1e11..1e14).contains(&a) => (Kind::Unix(1_000_000), "Unix milliseconds"),
            _ if (1e14..1e17).contains(&a) => (Kind::Unix(1_000), "Unix microseconds"),
            _ if a >= 1e17 || integral => (Kind::Unix(1), "nanoseconds since the epoch"),
            _ => {
                return Err(Error::BadTable {
                    detail: format!("time column '{}': {x} is neither Unix time nor Excel serial days", self.info.column),
                    hint: "pass --time-format unix-s, unix-ms, unix-ns or excel".into(),
                });
            }
        };
        self.info.format = name.into();
        self.kind = Some(kind);
        Ok(())
    }

    /// The column holds Arrow timestamps (UTC instants).
    pub fn arrow(&mut self) {
        self.info.format = "Arrow timestamp".into();
        self.info.offsets = true;
    }

    /// ns per unit when the times are Unix times.
    pub fn unix_unit(&self) -> Option<i64> {
        match self.kind {
            Some(Kind::Unix(f)) => Some(f),
            _ => None,
        }
    }

    /// An integer time as ns since the epoch (exact for Unix times).
    pub fn integer(&mut self, v: i64, at: &dyn Fn() -> String) -> Result<i64> {
        if self.kind.is_none() {
            self.detect_number(v as f64, true)?;
        }
        match self.kind {
            Some(Kind::Unix(f)) => v.checked_mul(f).ok_or_else(|| Error::BadTable {
                detail: format!("{}: time {v} overflows 64-bit nanoseconds as {}", at(), self.info.format),
                hint: "times must lie between 1677 and 2262; pass --time-format if the unit is wrong".into(),
            }),
            _ => self.number(v as f64, at),
        }
    }

    /// Start a new group (a tag of a long table): the daylight-saving
    /// repeat is resolved by order within a group.
    pub fn group(&mut self, g: &str) {
        if self.group.as_deref() != Some(g) {
            self.group = Some(g.to_string());
            self.prev = None;
            self.prev_offset = None;
        }
    }

    /// A text time as ns since the epoch; `at` names the line for messages.
    pub fn text(&mut self, s: &str, at: impl Fn() -> String) -> Result<i64> {
        let bad = |this: &Self| Error::BadTable {
            detail: format!("{}: time '{}' is not {}", at(), s.trim(), this.describe()),
            hint: "pass --time-format with the column's strftime format".into(),
        };
        if self.kind.is_none() {
            self.detect_text(std::iter::once(s))?;
        }
        match self.kind {
            None => Err(bad(self)),
            Some(Kind::Offset(_)) => {
                let t = self.offset_text(s).ok_or_else(|| bad(self))?;
                self.info.offsets = true;
                Ok(t)
            }
            Some(Kind::Naive(_)) => {
                let t =
                    parsed(&normalise(s), &self.items).and_then(|p| p.to_naive_datetime_with_offset(0).ok()).ok_or_else(|| bad(self))?;
                Ok(self.local(t))
            }
            Some(Kind::Unix(_) | Kind::Excel) => {
                if let Ok(v) = s.trim().parse::<i64>() {
                    return self.integer(v, &at);
                }
                let x = s.trim().replace(',', ".").parse::<f64>().map_err(|_| bad(self))?;
                self.number(x, &at)
            }
        }
    }

    /// Whether each text time is read on its own ([`offset_text`](Self::offset_text)):
    /// times with an offset need no time zone and no order.
    pub fn offset_times(&self) -> bool {
        matches!(self.kind, Some(Kind::Offset(_)))
    }

    /// A text time with an offset as ns since the epoch (`None`: it does
    /// not read; [`text`](Self::text) then says why). Pure, so that a long
    /// table's times are read in parallel; [`saw_offsets`](Self::saw_offsets) after.
    pub fn offset_text(&self, s: &str) -> Option<i64> {
        let fast = if self.rfc3339 { DateTime::parse_from_rfc3339(s.trim()).ok() } else { None };
        let t = match fast {
            Some(t) => t,
            None => parsed(&normalise(s), &self.items)?.to_datetime().ok()?,
        };
        t.timestamp_nanos_opt()
    }

    /// Record that times with offsets were read (by [`offset_text`](Self::offset_text)).
    pub fn saw_offsets(&mut self) {
        self.info.offsets = true;
    }

    /// A numeric time as ns since the epoch.
    pub fn number(&mut self, x: f64, at: &dyn Fn() -> String) -> Result<i64> {
        if self.kind.is_none() {
            self.detect_number(x, x.fract() == 0.0)?;
        }
        let out = || Error::BadTable {
            detail: format!("{}: time {x} is out of range for {}", at(), self.info.format),
            hint: "times must lie between 1677 and 2262; pass --time-format if the unit is wrong".into(),
        };
        match self.kind {
            Some(Kind::Unix(f)) => {
                let ns = x * f as f64;
                if !ns.is_finite() || ns.abs() > 9.2e18 {
                    return Err(out());
                }
                Ok(ns.round() as i64)
            }
            Some(Kind::Excel) => {
                // Serial day 0 is 1899-12-30 (the Lotus leap-year bug makes
                // every serial from 61 on line up with this epoch).
                let ms = (x * 86_400_000.0).round();
                if !ms.is_finite() || !(0.0..=1e15).contains(&ms) {
                    return Err(out());
                }
                let epoch = chrono::NaiveDate::from_ymd_opt(1899, 12, 30).expect("a date").and_hms_opt(0, 0, 0).expect("a time");
                Ok(self.local(epoch + chrono::Duration::milliseconds(ms as i64)))
            }
            _ => Err(Error::BadTable {
                detail: format!("{}: time column holds the number {x}, not {}", at(), self.describe()),
                hint: "pass --time-format unix-s, unix-ms, unix-ns or excel".into(),
            }),
        }
    }

    fn describe(&self) -> String {
        match (&self.given, &self.kind) {
            (Some(g), _) => format!("in the format '{g}'"),
            (None, Some(_)) => format!("in the format detected from the first times ({})", self.info.format),
            _ => "a time".into(),
        }
    }

    /// A wall-clock time through the time zone (UTC without one).
    fn local(&mut self, t: NaiveDateTime) -> i64 {
        self.info.naive = true;
        let Some(tz) = self.tz else { return t.and_utc().timestamp_nanos_opt().unwrap_or(i64::MAX) };
        let ns = |d: DateTime<chrono::Utc>| d.timestamp_nanos_opt().unwrap_or(i64::MAX);
        let (utc, crossing) = match tz.from_local_datetime(&t) {
            chrono::LocalResult::Single(d) => (ns(d.to_utc()), None),
            chrono::LocalResult::Ambiguous(early, late) => {
                // The repeated hour after clocks go back: historians write it
                // twice in wall-clock time. The second pass starts where the
                // wall clock steps back and lasts while times stay ambiguous.
                let second =
                    self.prev.is_some_and(|(p, was_second)| p > t || (was_second && tz.from_local_datetime(&p).single().is_none()));
                self.prev = Some((t, second));
                let d = if second { late } else { early };
                (ns(d.to_utc()), Some((ns(early.to_utc()), ns(late.to_utc()), true)))
            }
            chrono::LocalResult::None => {
                // Clocks went forward: this wall time does not exist. Read
                // it with the offset in force before the jump.
                let before = tz.offset_from_utc_datetime(&(t - chrono::Duration::hours(3))).fix();
                let d = (t - chrono::Duration::seconds(i64::from(before.local_minus_utc()))).and_utc();
                let (lo, hi) = ((t - chrono::Duration::hours(3)).and_utc(), (t + chrono::Duration::hours(3)).and_utc());
                (ns(d), Some((ns(lo), ns(hi), false)))
            }
        };
        if crossing.is_none_or(|(_, _, repeated)| !repeated) {
            self.prev = Some((t, false));
        }
        let offset = offset_at(tz, utc);
        if let Some((prev_ns, prev)) = self.prev_offset
            && prev != offset
        {
            self.shift(tz, prev_ns, utc);
        }
        if let Some((lo, hi, repeated)) = crossing {
            let s = self.shift(tz, lo, hi);
            if repeated {
                s.repeated += 1;
            } else {
                s.nonexistent += 1;
            }
        }
        self.prev_offset = Some((utc, offset));
        utc
    }

    /// The offset change between `lo` and `hi` (UTC ns), found to the second.
    fn shift(&mut self, tz: Tz, mut lo: i64, mut hi: i64) -> &mut DstShift {
        let before = offset_at(tz, lo);
        while hi - lo > 1_000_000_000 {
            let mid = lo + (hi - lo) / 2;
            if offset_at(tz, mid) == before { lo = mid } else { hi = mid }
        }
        let at = hi.div_euclid(1_000_000_000) * 1_000_000_000;
        self.shifts.entry(at).or_insert_with(|| DstShift {
            at: rfc3339(at),
            from_offset: fmt_offset(before),
            to_offset: fmt_offset(offset_at(tz, at)),
            repeated: 0,
            nonexistent: 0,
        })
    }

    /// What was read and how.
    pub fn finish(mut self) -> TimeInfo {
        self.info.dst = self.shifts.into_values().collect();
        self.info
    }
}

fn offset_at(tz: Tz, ns: i64) -> i32 {
    tz.offset_from_utc_datetime(&DateTime::from_timestamp_nanos(ns).naive_utc()).fix().local_minus_utc()
}

fn fmt_offset(secs: i32) -> String {
    let sign = if secs < 0 { '-' } else { '+' };
    let a = secs.abs();
    format!("{sign}{:02}:{:02}", a / 3600, a % 3600 / 60)
}

/// Parse `--timezone` (an IANA name such as `Europe/Berlin`).
pub fn parse_timezone(s: &str) -> Result<Tz> {
    s.trim().parse::<Tz>().map_err(|_| {
        let all: Vec<String> = chrono_tz::TZ_VARIANTS.iter().map(|z| z.name().to_string()).collect();
        Error::BadOption {
            option: "timezone",
            detail: format!(
                "'{s}' is not an IANA time zone{}; write e.g. Europe/Berlin or America/Chicago",
                crate::error::suggestion(&near_names(s, &all))
            ),
        }
    })
}

/// A time in `tz`'s local time (RFC 3339 with the offset), or UTC.
pub fn local_rfc3339(t_ns: i64, tz: Option<Tz>) -> String {
    match tz {
        None => rfc3339(t_ns),
        Some(tz) => DateTime::from_timestamp_nanos(t_ns).with_timezone(&tz).to_rfc3339_opts(chrono::SecondsFormat::AutoSi, true),
    }
}

/// Delimiter and decimal separator of a CSV file, from its first lines: the
/// delimiter among `,`, `;`, tab and `|` that splits the header and the next
/// lines into the same number (> 1) of fields; decimal comma when the
/// delimiter is not `,` and numbers are written `12,5` and never `12.5`.
pub fn sniff_csv(head: &str) -> (u8, bool) {
    let lines: Vec<&str> = head.lines().filter(|l| !l.trim().is_empty()).take(30).collect();
    let fields = |l: &str, d: char| split_fields(l, d).len();
    let mut best = (b',', 0usize);
    for d in [',', ';', '\t', '|'] {
        let Some(first) = lines.first() else { break };
        let n = fields(first, d);
        // A torn last line (a partial read) is not held against it.
        let body = &lines[1..lines.len().saturating_sub(1).max(1.min(lines.len()))];
        if n > 1 && body.iter().all(|l| fields(l, d) == n) && n > best.1 {
            best = (d as u8, n);
        }
    }
    let delim = best.0;
    if delim == b',' {
        return (delim, false);
    }
    let (mut comma, mut dot) = (0, 0);
    for l in lines.iter().skip(1) {
        for f in split_fields(l, delim as char) {
            let f = f.trim();
            let digits = |s: &str| !s.is_empty() && s.bytes().all(|b| b.is_ascii_digit());
            let f = f.strip_prefix(['-', '+']).unwrap_or(f);
            if let Some((a, b)) = f.split_once(',') {
                comma += usize::from(digits(a) && digits(b));
            } else if let Some((a, b)) = f.split_once('.') {
                dot += usize::from(digits(a) && digits(b));
            }
        }
    }
    (delim, comma > 0 && dot == 0)
}

/// The fields of a CSV line (RFC 4180 quotes: a quoted field may hold the
/// delimiter, line breaks and doubled quotes); the line ends at the first
/// unquoted line break, so a file's head gives its header.
pub fn split_fields(line: &str, delim: char) -> Vec<String> {
    let (mut fields, mut field, mut quoted, mut chars) = (Vec::new(), String::new(), false, line.chars().peekable());
    while let Some(c) = chars.next() {
        match (c, quoted) {
            ('"', true) if chars.peek() == Some(&'"') => {
                field.push('"');
                chars.next();
            }
            ('"', true) => quoted = false,
            ('"', false) if field.is_empty() => quoted = true,
            (c, false) if c == delim => fields.push(std::mem::take(&mut field)),
            ('\n', false) => break,
            ('\r', false) => {}
            (c, _) => field.push(c),
        }
    }
    fields.push(field);
    fields
}

/// A text value cell: a number (`12.5`, or `12,5` with a decimal comma), an
/// empty cell (`None`), or a status text (`Err(Some(status))`); anything
/// else `Err(None)`.
pub fn cell(s: &str, decimal_comma: bool) -> std::result::Result<Option<f64>, Option<&'static str>> {
    let t = s.trim();
    if t.is_empty() {
        return Ok(None);
    }
    let parsed = if decimal_comma && t.contains(',') { t.replacen(',', ".", 1).parse::<f64>() } else { t.parse::<f64>() };
    match parsed {
        Ok(v) if v.is_finite() => Ok(Some(v)),
        _ => Err(status(t)),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn units_split_from_headers() {
        assert_eq!(split_unit("FIC101.PV [m3/h]"), ("FIC101.PV".into(), Some("m3/h".into())));
        assert_eq!(split_unit("TI-7 (degC)"), ("TI-7".into(), Some("degC".into())));
        assert_eq!(split_unit("f(x)"), ("f(x)".into(), None));
        assert_eq!(split_unit("y[1]"), ("y".into(), Some("1".into())));
    }

    #[test]
    fn time_columns_by_name() {
        let names: Vec<String> = ["Tag", "Date Time", "Value"].iter().map(|s| s.to_string()).collect();
        assert_eq!(find_time_column(&names, None).unwrap(), 1);
        let e = find_time_column(&["Timestmp".to_string(), "A".into()], None).unwrap_err().to_string();
        assert!(e.contains("did you mean 'Timestmp'") && e.contains("--time-column"), "{e}");
        assert_eq!(find_time_column(&["when".to_string(), "A".into()], Some("WHEN")).unwrap(), 0);
    }

    #[test]
    fn formats_detected() {
        let cases = [
            ("2026-03-01T08:00:00+01:00", 1_772_348_400),
            ("2026-03-01 07:00:00Z", 1_772_348_400),
            ("2026-03-01 07:00:00.250", 1_772_348_400),
            ("01-Mar-26 07:00:00", 1_772_348_400),
            ("3/1/2026 7:00:00 AM", 1_772_348_400),
            ("01.03.2026 07:00:00", 1_772_348_400),
            ("1772348400", 1_772_348_400),
            ("1772348400000", 1_772_348_400),
        ];
        for (s, secs) in cases {
            let mut r = TimeReader::new("t", None, None).unwrap();
            let t = r.text(s, || "line 2".into()).unwrap();
            assert_eq!(t.div_euclid(1_000_000_000), secs, "{s}: {}", r.info.format);
        }
        let mut r = TimeReader::new("t", None, None).unwrap();
        // Excel: 46082.291666… is 2026-03-01 07:00.
        let t = r.number(46_082.0 + 7.0 / 24.0, &|| "row 2".into()).unwrap();
        assert_eq!(t / 1_000_000_000, 1_772_348_400);
    }

    #[test]
    fn the_repeated_hour_is_placed_by_order() {
        let tz = parse_timezone("Europe/Berlin").unwrap();
        let mut r = TimeReader::new("t", None, Some(tz)).unwrap();
        let times: Vec<i64> = [
            "2026-10-25 01:30:00",
            "2026-10-25 02:00:00",
            "2026-10-25 02:30:00",
            "2026-10-25 02:00:00",
            "2026-10-25 02:30:00",
            "2026-10-25 03:00:00",
        ]
        .iter()
        .map(|s| r.text(s, || "line".into()).unwrap() / 1_000_000_000)
        .collect();
        let d: Vec<i64> = times.windows(2).map(|w| w[1] - w[0]).collect();
        assert_eq!(d, [1800; 5]);
        let info = r.finish();
        assert_eq!(info.dst.len(), 1);
        assert_eq!(info.dst[0].repeated, 4);
        assert_eq!((info.dst[0].from_offset.as_str(), info.dst[0].to_offset.as_str()), ("+02:00", "+01:00"));
    }

    #[test]
    fn delimiters_and_decimal_commas() {
        assert_eq!(sniff_csv("Timestamp;A [m3/h];B\n01.03.2026 08:00:00;12,5;3\n"), (b';', true));
        assert_eq!(sniff_csv("Timestamp,A,B\n2026-03-01T08:00:00Z,12.5,\"3,1\"\n"), (b',', false));
        assert_eq!(sniff_csv("t;a\n1;2.5\n"), (b';', false));
        assert_eq!(cell("12,5", true), Ok(Some(12.5)));
        assert_eq!(cell(" i/o  timeout ", false), Err(Some("I/O Timeout")));
        assert_eq!(cell("oops", false), Err(None));
        assert_eq!(cell("NaN", false), Err(None));
    }
}
