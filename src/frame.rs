//! Raw samples as read from a log ([`RawLog`]) and the aligned, uniformly
//! sampled [`TagFrame`] every diagnostic works on.
//!
//! Alignment rules (documented in `docs/architecture.md`):
//! - the grid period is given, or inferred as the median spacing between
//!   consecutive samples of the same tag, pooled over all tags;
//! - every sample snaps to the nearest grid point (jitter below half a period
//!   disappears); when two samples of one tag snap to the same point the one
//!   nearer the grid point wins and the collision is counted;
//! - a grid point with no sample is a gap: value NaN, invalid. Nothing is
//!   interpolated. `hold_ns` (off by default) forward-fills for at most that
//!   long, for historians that store on change;
//! - with `hold_stored_on_change`, a tag without a hold of its own whose
//!   holes look stored on change ([`stored_on_change`]) is held from its last
//!   sample across them, and a state tag (`state_tags`: a loop's mode or set
//!   point, an MPC's status or limit) across any hole, while the historian
//!   was up ([`AutoHold`]);
//! - only samples of `good` quality are valid.

use crate::error::{Error, Result};

/// Quality of one stored sample, as historians report it.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Quality {
    /// Trusted value.
    Good,
    /// The historian doubts the value; treated as invalid.
    Uncertain,
    /// Known-bad value (sensor fault, comms loss); invalid.
    Bad,
}

impl Quality {
    /// Parse a quality label. `good`/`ok` (any case) is good, `uncertain` is
    /// uncertain, anything else is bad.
    pub fn from_label(s: &str) -> Quality {
        // Called per row of a long table: compared in place, no lowercase copy.
        let s = s.trim();
        let is = |words: &[&str]| words.iter().any(|w| s.eq_ignore_ascii_case(w));
        if is(&["good", "ok", "g"]) {
            Quality::Good
        } else if is(&["uncertain", "u", "questionable"]) {
            Quality::Uncertain
        } else {
            Quality::Bad
        }
    }

    /// OPC DA quality code: 192–255 good, 64–191 uncertain, below 64 bad.
    pub fn from_opc(code: i64) -> Quality {
        match code {
            192.. => Quality::Good,
            64..=191 => Quality::Uncertain,
            _ => Quality::Bad,
        }
    }

    /// The label written by our writers.
    pub fn label(self) -> &'static str {
        match self {
            Quality::Good => "good",
            Quality::Uncertain => "uncertain",
            Quality::Bad => "bad",
        }
    }
}

/// The samples of one tag in file order, before alignment.
///
/// `value` is NaN where the file had null/missing; such samples are invalid
/// whatever their quality.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct TagSeries {
    /// Tag name (`LC2.pv`).
    pub tag: String,
    /// Sample times, nanoseconds since the Unix epoch (UTC).
    pub t_ns: Vec<i64>,
    /// Values; NaN = missing.
    pub value: Vec<f64>,
    /// Per-sample quality.
    pub quality: Vec<Quality>,
    /// The historian's status text of each sample (`I/O Timeout`), kept as
    /// its quality label; empty when no sample has one, else one per sample.
    pub status: Vec<Option<&'static str>>,
    /// Engineering unit from the file (a header `TAG [unit]`), if any.
    pub unit: Option<String>,
}

impl TagSeries {
    /// An empty series for `tag`.
    pub fn new(tag: impl Into<String>) -> Self {
        TagSeries { tag: tag.into(), ..Default::default() }
    }

    /// Append one sample.
    pub fn push(&mut self, t_ns: i64, value: f64, quality: Quality) {
        self.t_ns.push(t_ns);
        self.value.push(value);
        self.quality.push(quality);
        if !self.status.is_empty() {
            self.status.push(None);
        }
    }

    /// Append an invalid sample carrying a historian status text.
    pub fn push_status(&mut self, t_ns: i64, status: &'static str) {
        if self.status.is_empty() {
            self.status.resize(self.len(), None);
        }
        self.t_ns.push(t_ns);
        self.value.push(f64::NAN);
        self.quality.push(Quality::Bad);
        self.status.push(Some(status));
    }

    /// Samples per status text, in the order of the texts' first use.
    pub fn status_counts(&self) -> Vec<(&'static str, usize)> {
        let mut out: Vec<(&'static str, usize)> = Vec::new();
        for s in self.status.iter().flatten() {
            match out.iter_mut().find(|(t, _)| t == s) {
                Some((_, n)) => *n += 1,
                None => out.push((s, 1)),
            }
        }
        out
    }

    /// The quality label of sample `i`: its status text, else its quality.
    pub fn label(&self, i: usize) -> &'static str {
        self.status.get(i).copied().flatten().unwrap_or_else(|| self.quality[i].label())
    }

    /// Number of samples.
    pub fn len(&self) -> usize {
        self.t_ns.len()
    }

    /// True when there are no samples.
    pub fn is_empty(&self) -> bool {
        self.t_ns.is_empty()
    }

    /// Whether sample `i` is usable: finite value and good quality.
    pub fn is_valid(&self, i: usize) -> bool {
        self.value[i].is_finite() && self.quality[i] == Quality::Good
    }

    /// Check time order: duplicates and backwards steps are errors unless
    /// `sort` is set, in which case samples are stably sorted by time and
    /// exact duplicates keep the last one.
    pub fn check_order(&mut self, sort: bool) -> Result<()> {
        // The usual case in one pass.
        if self.t_ns.windows(2).all(|w| w[1] > w[0]) {
            return Ok(());
        }
        let backwards = self.t_ns.windows(2).position(|w| w[1] < w[0]);
        if let Some(i) = backwards {
            if !sort {
                return Err(Error::BackwardsTimestamp {
                    tag: self.tag.clone(),
                    index: i + 1,
                    time: rfc3339(self.t_ns[i + 1]),
                    previous: rfc3339(self.t_ns[i]),
                });
            }
            let mut idx: Vec<usize> = (0..self.len()).collect();
            idx.sort_by_key(|&i| self.t_ns[i]);
            self.t_ns = idx.iter().map(|&i| self.t_ns[i]).collect();
            self.value = idx.iter().map(|&i| self.value[i]).collect();
            self.quality = idx.iter().map(|&i| self.quality[i]).collect();
            if !self.status.is_empty() {
                self.status = idx.iter().map(|&i| self.status[i]).collect();
            }
        }
        if let Some(i) = self.t_ns.windows(2).position(|w| w[1] == w[0]) {
            if !sort {
                return Err(Error::DuplicateTimestamp { tag: self.tag.clone(), time: rfc3339(self.t_ns[i + 1]), index: i + 1 });
            }
            let mut keep = vec![true; self.len()];
            for j in 0..self.len().saturating_sub(1) {
                if self.t_ns[j] == self.t_ns[j + 1] {
                    keep[j] = false;
                }
            }
            let mut k = keep.iter();
            self.t_ns.retain(|_| *k.next().unwrap());
            let mut k = keep.iter();
            self.value.retain(|_| *k.next().unwrap());
            let mut k = keep.iter();
            self.quality.retain(|_| *k.next().unwrap());
            let mut k = keep.iter();
            self.status.retain(|_| *k.next().unwrap());
        }
        Ok(())
    }
}

/// One channel of an MCAP file, as `info` reports it.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct ChannelInfo {
    /// Channel topic.
    pub topic: String,
    /// Message encoding (`json`).
    pub message_encoding: String,
    /// Schema name, if any.
    pub schema: Option<String>,
    /// Schema encoding (`jsonschema`), if any.
    pub schema_encoding: Option<String>,
    /// Messages read from this channel; for a channel not decoded in an
    /// indexed file, the file's count from the summary statistics.
    pub messages: u64,
    /// Tags this channel contributed.
    pub tags: Vec<String>,
    /// How its messages are read: `tag_sample`, `tag_block`, `json_fields`,
    /// `protobuf_fields`, `ros2_fields`, or `unsupported`.
    pub decoder: String,
    /// Why the channel is not read (null when it is).
    pub unsupported: Option<String>,
}

/// Where a log came from and how it was laid out.
#[derive(Debug, Clone, Default, PartialEq, serde::Serialize)]
pub struct SourceInfo {
    /// `mcap`, `parquet` or `csv`.
    pub format: String,
    /// `wide`, `long`, `tag_sample`, `json_fields`, or a mix.
    pub layout: String,
    /// MCAP channels (empty for tables).
    pub channels: Vec<ChannelInfo>,
    /// MCAP chunk compressions seen (`zstd`, `lz4`, `none`).
    pub compression: Vec<String>,
    /// Whether the MCAP summary/index was used to read selectively.
    pub indexed: bool,
    /// Messages or rows skipped because they were outside the selection.
    pub skipped: u64,
    /// Set when the file was damaged and only part of it was read
    /// (`--salvage`): what was lost, in words.
    pub salvage: Option<String>,
    /// With `--salvage`: each stretch of the file that could not be read,
    /// with its time span and channels (empty when nothing was lost, e.g. a
    /// damaged summary over an intact data section).
    pub lost: Vec<LostSpan>,
    /// Tables: how the time column was read (name, format, time zone,
    /// daylight-saving shifts); `None` for MCAP.
    pub time: Option<TimeInfo>,
    /// What the reader assumed or adjusted that the user should know (one
    /// line each, printed as warnings).
    pub notes: Vec<String>,
}

/// How a table's time column was read.
#[derive(Debug, Clone, Default, PartialEq, serde::Serialize)]
pub struct TimeInfo {
    /// The column's name in the file.
    pub column: String,
    /// The format detected or given (`ISO 8601 with offset`, `Unix seconds`,
    /// `dd-Mon-yy HH:MM:SS (PI)`, a strftime format, `timestamp` for an
    /// Arrow timestamp column).
    pub format: String,
    /// The IANA time zone wall-clock times were read in (`--timezone`).
    pub timezone: Option<String>,
    /// Whether times were wall-clock times without an offset.
    pub naive: bool,
    /// Whether times carried their own UTC offset.
    pub offsets: bool,
    /// The daylight-saving shifts crossed by wall-clock times.
    pub dst: Vec<DstShift>,
}

/// One change of a time zone's offset within a log of wall-clock times.
#[derive(Debug, Clone, Default, PartialEq, serde::Serialize)]
pub struct DstShift {
    /// The instant of the change (RFC 3339 UTC).
    pub at: String,
    /// Offset before (`+02:00`).
    pub from_offset: String,
    /// Offset after (`+01:00`).
    pub to_offset: String,
    /// Samples in the repeated hour (clocks back), placed by file order:
    /// the first pass before the change, the second after.
    pub repeated: usize,
    /// Samples at wall times that do not exist (clocks forward), read with
    /// the offset before the change.
    pub nonexistent: usize,
}

/// One damaged stretch of an MCAP file that `--salvage` skipped: the
/// messages of `channels` with log times in `from_ns ..= to_ns` that it held
/// are lost (messages of the same times in neighbouring, intact chunks are
/// kept). Nothing is filled in for them: on the grid they are gaps.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct LostSpan {
    /// First log time the damaged record covered, ns since the epoch.
    pub from_ns: i64,
    /// Last log time it covered (inclusive); `None` when the file is cut
    /// there and everything after `from_ns` is missing.
    pub to_ns: Option<i64>,
    /// `from_ns` as RFC 3339.
    pub from: String,
    /// `to_ns` as RFC 3339.
    pub to: Option<String>,
    /// Topics of the channels that lost messages there.
    pub channels: Vec<String>,
    /// Tags of those channels (for `forensics.TagSample` channels, the topic).
    pub tags: Vec<String>,
    /// Whether `channels` is exact (from the chunk's message index, or the
    /// summary's per-channel message counts) rather than every channel that
    /// may have had messages there.
    pub channels_exact: bool,
    /// Messages lost, when the summary's statistics tell.
    pub messages: Option<u64>,
    /// Byte offset of the damaged record in the file.
    pub offset: u64,
    /// What was wrong with it.
    pub cause: String,
}

/// All samples read from one log, per tag, unaligned.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct RawLog {
    /// One series per tag, in a stable (sorted by name) order.
    pub series: Vec<TagSeries>,
    /// What the reader saw.
    pub source: SourceInfo,
}

impl RawLog {
    /// Sort series by tag name so every reader gives the same order.
    pub fn normalise(&mut self) {
        self.series.sort_by(|a, b| a.tag.cmp(&b.tag));
    }

    /// Names of all tags.
    pub fn tags(&self) -> Vec<&str> {
        self.series.iter().map(|s| s.tag.as_str()).collect()
    }

    /// Earliest and latest sample time over all tags.
    pub fn span_ns(&self) -> Option<(i64, i64)> {
        let lo = self.series.iter().filter_map(|s| s.t_ns.first()).min()?;
        let hi = self.series.iter().filter_map(|s| s.t_ns.last()).max()?;
        Some((*lo, *hi))
    }
}

/// How to put a [`RawLog`] on a uniform grid.
#[derive(Debug, Clone, Default, PartialEq)]
#[non_exhaustive]
pub struct AlignOptions {
    /// Grid period in ns; `None` infers the median spacing.
    pub period_ns: Option<i64>,
    /// Forward-fill a missing grid point from the last valid sample at most
    /// this long ago (ns). Default 0: never fill.
    pub hold_ns: i64,
    /// Per tag, instead of `hold_ns` (store-on-change tags among tags
    /// sampled regularly): one tag's rule never fills another's outage.
    pub hold_tags: Vec<(String, i64)>,
    /// Hold the tags whose holes look stored on change, those without a rule
    /// in `hold_tags` and only while `hold_ns` is 0 (a rule for every tag is
    /// the user's choice); see [`AutoHold`]. Default off: nothing filled.
    pub hold_stored_on_change: bool,
    /// Tags that are states (a loop's mode or set point, an MPC's status or
    /// limit: written when they change), held across any hole while the
    /// historian was up ([`AutoHold`]), unless `hold_tags` gives them a rule. Whatever `hold_ns` says: a hold
    /// of minutes for every tag would leave a mode written once an hour
    /// mostly unknown.
    pub state_tags: Vec<String>,
}

impl AlignOptions {
    /// The hold of `tag`, ns.
    pub fn hold_for(&self, tag: &str) -> i64 {
        self.hold_tags.iter().find(|(t, _)| t == tag).map_or(self.hold_ns, |&(_, h)| h)
    }

    /// Whether `tag` is held by [`AutoHold`]'s rules, and as a state.
    fn auto_hold(&self, tag: &str) -> Option<bool> {
        if self.hold_tags.iter().any(|(t, _)| t == tag) {
            None
        } else if self.state_tags.iter().any(|t| t == tag) {
            Some(true)
        } else {
            (self.hold_stored_on_change && self.hold_ns == 0).then_some(false)
        }
    }
}

/// A tag held across its holes without a rule of the user's
/// ([`AlignOptions::hold_stored_on_change`], [`AlignOptions::state_tags`]).
///
/// A historian that stores on change writes a sample when the value moves
/// more than its deadband: a steady stretch leaves a hole on the grid, and
/// the value there is the last one stored. Left with its holes such a tag
/// reads as mostly invalid. Every hole up to the tag's usual length
/// (`usual`, see [`stored_on_change`]) is held; a longer one too while the
/// historian stored another tag (it was up and the value did not move: a
/// stuck valve's pv is such a hole). An outage stays a hole: with tags
/// sampled regularly in the log (a sample at nine in ten grid points or
/// more), the stretch where none of them has a sample, and a hole is held
/// up to its start; with none (every tag stored on change, so the whole
/// historian is silent wherever nothing moved), a hole in which no other
/// tag was stored. There, a hole that spans an outage and the steady
/// stretches around it is held across it. A state is held so across any
/// hole, and its usual ones whole when they look stored on change.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
pub struct AutoHold {
    /// A state (mode, set point, status, limit) rather than a value stored
    /// on change.
    pub state: bool,
    /// The tag's usual hole, grid points (nine in ten are no longer); 0
    /// for a state whose holes do not look stored on change.
    pub usual: usize,
    /// Grid points filled.
    pub filled: usize,
    /// The longest hole filled, grid points.
    pub longest: usize,
}

/// Statistics of one tag's alignment.
#[derive(Debug, Clone, Default, PartialEq, serde::Serialize)]
pub struct AlignStats {
    /// Samples in the file for this tag.
    pub raw_samples: usize,
    /// Two samples snapped to the same grid point (the nearer one kept).
    pub collisions: usize,
    /// Grid points filled by `hold`.
    pub held: usize,
    /// Holes held without a rule of the user's, when there were any.
    pub auto_hold: Option<AutoHold>,
}

/// The grid a log is aligned to: origin, period and length.
struct Grid {
    lo: i64,
    period_ns: i64,
    len: usize,
}

impl Grid {
    fn new(log: &RawLog, opts: &AlignOptions) -> Result<Grid> {
        let (lo, hi) = log.span_ns().ok_or_else(|| Error::EmptySelection {
            what: "the log".into(),
            hint: "the file holds no samples for the selected tags and time range".into(),
        })?;
        let period_ns = match opts.period_ns {
            Some(p) if p > 0 => p,
            Some(p) => {
                return Err(Error::BadOption { option: "period_ns", detail: format!("must be positive, got {p} ns") });
            }
            None => infer_period_ns(log).ok_or_else(|| Error::EmptySelection {
                what: "the log".into(),
                hint: "no tag has two samples with distinct times, so no period can be inferred; pass --period".into(),
            })?,
        };
        // Put grid points on round times (multiples of the period since the
        // epoch) when the data allow it, so jitter in the first sample does
        // not leak into every grid time.
        let rounded = (lo + period_ns / 2).div_euclid(period_ns) * period_ns;
        let lo = if (lo - rounded).abs() <= period_ns / 4 { rounded } else { lo };
        let span = (hi - lo) as i128;
        let len = (span / period_ns as i128 + i128::from(span % period_ns as i128 * 2 >= period_ns as i128)) as usize + 1;
        Ok(Grid { lo, period_ns, len })
    }

    fn frame(&self, tags: usize) -> TagFrame {
        TagFrame {
            start_ns: self.lo,
            period_ns: self.period_ns,
            len: self.len,
            tags: Vec::with_capacity(tags),
            columns: Vec::with_capacity(tags),
            valid: Vec::with_capacity(tags),
            stats: Vec::with_capacity(tags),
        }
    }
}

impl TagFrame {
    /// Align one series onto `grid` as the next column.
    /// `stored[k]` is set where the tag has a sample, for
    /// [`hold_automatically`](Self::hold_automatically).
    fn push(&mut self, grid: &Grid, s: &TagSeries, opts: &AlignOptions, stored: &mut [bool]) {
        let Grid { lo, period_ns, len } = *grid;
        let mut col = vec![f64::NAN; len];
        let mut ok = vec![false; len];
        // Distance (ns) of the sample currently held at each point; only
        // needed to resolve collisions.
        let mut dist = vec![i64::MAX; len];
        let mut st = AlignStats { raw_samples: s.len(), ..Default::default() };
        for i in 0..s.len() {
            let off = s.t_ns[i] - lo;
            let k = ((off + period_ns / 2).div_euclid(period_ns)) as usize;
            let k = k.min(len - 1);
            let d = (off - k as i64 * period_ns).abs();
            if dist[k] != i64::MAX {
                st.collisions += 1;
                if d >= dist[k] {
                    continue;
                }
            }
            dist[k] = d;
            col[k] = s.value[i];
            ok[k] = s.is_valid(i);
        }
        for (up, &d) in stored.iter_mut().zip(&dist) {
            *up |= d != i64::MAX;
        }
        let hold_ns = opts.hold_for(&s.tag);
        if hold_ns > 0 {
            let max_steps = (hold_ns / period_ns) as usize;
            let mut last: Option<usize> = None;
            for k in 0..len {
                if ok[k] {
                    last = Some(k);
                } else if dist[k] == i64::MAX
                    && let Some(l) = last.filter(|&l| k - l <= max_steps)
                {
                    col[k] = col[l];
                    ok[k] = true;
                    st.held += 1;
                }
            }
        }
        self.tags.push(s.tag.clone());
        self.columns.push(col);
        self.valid.push(ok);
        self.stats.push(st);
    }
}

/// Aligned, uniformly sampled tags.
///
/// Column `j`, sample `k` is the value of `tags[j]` at
/// `start_ns + k * period_ns`; `valid[j][k]` says whether it may be used.
/// Invalid points hold NaN unless the file had a (bad-quality) value there.
#[derive(Debug, Clone, PartialEq)]
pub struct TagFrame {
    /// Time of sample 0, ns since the Unix epoch.
    pub start_ns: i64,
    /// Grid period, ns.
    pub period_ns: i64,
    /// Number of grid points.
    pub len: usize,
    /// Tag names, one per column.
    pub tags: Vec<String>,
    /// Values, one column per tag.
    pub columns: Vec<Vec<f64>>,
    /// Validity, one column per tag.
    pub valid: Vec<Vec<bool>>,
    /// Per-tag alignment statistics.
    pub stats: Vec<AlignStats>,
}

impl TagFrame {
    /// Put `log` on a uniform grid (see the module docs for the rules).
    ///
    /// # Errors
    /// [`Error::EmptySelection`] when the log has no samples, or fewer than
    /// two so that no period can be inferred.
    pub fn align(log: &RawLog, opts: &AlignOptions) -> Result<TagFrame> {
        let grid = Grid::new(log, opts)?;
        let mut frame = grid.frame(log.series.len());
        let mut stored = vec![false; grid.len];
        for s in &log.series {
            frame.push(&grid, s, opts, &mut stored);
        }
        frame.hold_automatically(opts, &stored);
        Ok(frame)
    }

    /// [`align`](Self::align) taking the log, each tag's raw samples freed
    /// as soon as its column is made: the peak is the log plus one column
    /// instead of the log plus the whole frame (a week of 200 tags at 1 s,
    /// 121 M values: 2.1 GB instead of 3.2 GB). Same result as `align`; the
    /// log's source description is returned beside it.
    pub fn align_owned(log: RawLog, opts: &AlignOptions) -> Result<(TagFrame, SourceInfo)> {
        let grid = Grid::new(&log, opts)?;
        let mut frame = grid.frame(log.series.len());
        let mut stored = vec![false; grid.len];
        for s in log.series {
            frame.push(&grid, &s, opts, &mut stored);
        }
        frame.hold_automatically(opts, &stored);
        Ok((frame, log.source))
    }

    /// The holds of [`AutoHold`]; `stored[k]`: some tag has a sample at grid
    /// point `k`.
    fn hold_automatically(&mut self, opts: &AlignOptions, stored: &[bool]) {
        // A grid point without a sample (a bad-quality one is not a hole).
        let holes = |col: &[f64], ok: &[bool]| runs(&col.iter().zip(ok).map(|(v, &ok)| !ok && !v.is_finite()).collect::<Vec<_>>(), true);
        // Each held tag with its holes and its usual hole (none for a state
        // without holes: the masks below cost a pass over every tag).
        let held: Vec<(usize, bool, usize, Vec<std::ops::Range<usize>>)> = (0..self.tags.len())
            .filter_map(|j| {
                let state = opts.auto_hold(&self.tags[j])?;
                let holes = holes(&self.columns[j], &self.valid[j]);
                let mut lens: Vec<usize> = holes.iter().map(|r| r.len()).collect();
                lens.sort_unstable();
                let usual = match stored_on_change(&lens) {
                    Some(u) => u,
                    None if state && !lens.is_empty() => 0,
                    None => return None,
                };
                Some((j, state, usual, holes))
            })
            .collect();
        if held.is_empty() {
            return;
        }
        // Where the historian was up. With tags sampled regularly (a sample
        // at nine in ten grid points or more), it was down where none of
        // them has one: a long hole is held up to there. Without any (every
        // tag stored on change, the whole historian silent wherever nothing
        // moved), a hole is held where another tag was stored in it:
        // up[r.end] > up[r.start], up[k] counting the grid points before k
        // where some tag was (the hole's own tag has no sample there); only
        // then is it needed.
        let regular: Vec<usize> = (0..self.tags.len()).filter(|&j| self.stats[j].raw_samples * 10 >= self.len * 9).collect();
        let down: Option<Vec<bool>> = (!regular.is_empty())
            .then(|| (0..self.len).map(|k| !regular.iter().any(|&j| self.valid[j][k] || self.columns[j][k].is_finite())).collect());
        let up: Vec<u32> = if down.is_some() {
            Vec::new()
        } else {
            std::iter::once(0)
                .chain(stored.iter().scan(0, |n, &up| {
                    *n += u32::from(up);
                    Some(*n)
                }))
                .collect()
        };
        for (j, state, usual, holes) in held {
            let (col, ok) = (&mut self.columns[j], &mut self.valid[j]);
            let mut h = AutoHold { state, usual, filled: 0, longest: 0 };
            for r in holes {
                if r.start == 0 || !ok[r.start - 1] {
                    continue;
                }
                // Held from the valid sample before it: a usual hole whole,
                // a longer one while the historian was up.
                let end = match &down {
                    _ if r.len() <= usual => r.end,
                    Some(down) => r.clone().find(|&k| down[k]).unwrap_or(r.end),
                    None if up[r.end] > up[r.start] => r.end,
                    None => r.start,
                };
                if end > r.start {
                    let last = col[r.start - 1];
                    col[r.start..end].fill(last);
                    ok[r.start..end].fill(true);
                    h.filled += end - r.start;
                    h.longest = h.longest.max(end - r.start);
                }
            }
            if h.filled > 0 {
                self.stats[j].auto_hold = Some(h);
            }
        }
    }

    /// The samples `range` of every column, as a frame of their own (sample 0
    /// of the result is sample `range.start` of this one). The range is
    /// clipped to the frame.
    pub fn slice(&self, range: std::ops::Range<usize>) -> TagFrame {
        let end = range.end.min(self.len);
        let start = range.start.min(end);
        TagFrame {
            start_ns: self.time_ns(start),
            period_ns: self.period_ns,
            len: end - start,
            tags: self.tags.clone(),
            columns: self.columns.iter().map(|c| c[start..end].to_vec()).collect(),
            valid: self.valid.iter().map(|c| c[start..end].to_vec()).collect(),
            stats: self.stats.clone(),
        }
    }

    /// Grid period in seconds.
    pub fn period_secs(&self) -> f64 {
        self.period_ns as f64 / 1e9
    }

    /// Time of grid point `k`, ns since the epoch.
    pub fn time_ns(&self, k: usize) -> i64 {
        self.start_ns + k as i64 * self.period_ns
    }

    /// Time of the last grid point.
    pub fn end_ns(&self) -> i64 {
        self.time_ns(self.len.saturating_sub(1))
    }

    /// Grid index nearest `t_ns`, clamped to the frame.
    pub fn index_of(&self, t_ns: i64) -> usize {
        let k = ((t_ns - self.start_ns) as f64 / self.period_ns as f64).round();
        k.clamp(0.0, self.len.saturating_sub(1) as f64) as usize
    }

    /// Column index of `tag`.
    pub fn column(&self, tag: &str) -> Option<usize> {
        self.tags.iter().position(|t| t == tag)
    }

    /// Column index of `tag`, or [`Error::UnknownTag`] naming close matches.
    pub fn require(&self, tag: &str) -> Result<usize> {
        self.column(tag).ok_or_else(|| Error::UnknownTag { tag: tag.to_string(), near: near_names(tag, &self.tags) })
    }

    /// Number of valid points of column `j`.
    pub fn valid_count(&self, j: usize) -> usize {
        self.valid[j].iter().filter(|&&v| v).count()
    }

    /// Runs of invalid points of column `j` as half-open index ranges.
    pub fn gaps(&self, j: usize) -> Vec<std::ops::Range<usize>> {
        runs(&self.valid[j], false)
    }
}

/// Whether a tag's hole lengths (sorted, grid points) look like store on
/// change: at least 10 holes, nine in ten of them at most 30 points. A
/// historian that stores on change writes a sample when the value moves
/// more than its deadband, so a steady stretch leaves a short hole on the
/// grid, again and again; an outage leaves a few long ones. Returns the
/// hold (grid points) that fills nine in ten of them, the longest left as
/// holes.
pub fn stored_on_change(sorted_lens: &[usize]) -> Option<usize> {
    if sorted_lens.len() < 10 {
        return None;
    }
    let p90 = sorted_lens[(sorted_lens.len() * 9).div_ceil(10) - 1];
    (p90 <= 30).then_some(p90)
}

/// Half-open ranges where `mask[k] == value`.
pub fn runs(mask: &[bool], value: bool) -> Vec<std::ops::Range<usize>> {
    let mut out = Vec::new();
    let mut start = None;
    for (k, &m) in mask.iter().enumerate() {
        match (m == value, start) {
            (true, None) => start = Some(k),
            (false, Some(s)) => {
                out.push(s..k);
                start = None;
            }
            _ => {}
        }
    }
    if let Some(s) = start {
        out.push(s..mask.len());
    }
    out
}

/// Median positive spacing between consecutive samples of each tag, pooled,
/// rounded to three significant digits (a jittered 1 s log gives 1 s, not
/// 1.000003 s; pass `--period` for anything finer).
pub fn infer_period_ns(log: &RawLog) -> Option<i64> {
    let spacings = || log.series.iter().flat_map(|s| s.t_ns.windows(2).map(|w| w[1] - w[0]).filter(|&x| x > 0));
    median_low(spacings).map(three_significant_digits)
}

/// The element of rank `n / 2` (0-based) of the values `values()` yields,
/// i.e. what sorting them all and taking the middle one gives, without
/// holding them: collecting every spacing of a week of 200 tags at 1 s was
/// 121 M × 8 bytes (twice that while the vector grew). Radix selection on
/// 16-bit digits, one pass per digit, stopping as soon as the candidates fit
/// in a small vector; equal spacings (regular sampling) end it after one.
fn median_low<I: Iterator<Item = i64>>(values: impl Fn() -> I) -> Option<i64> {
    const SMALL: u64 = 1 << 20;
    let (mut n, mut min, mut max) = (0u64, i64::MAX, i64::MIN);
    for x in values() {
        n += 1;
        min = min.min(x);
        max = max.max(x);
    }
    if n == 0 {
        return None;
    }
    if min == max {
        return Some(min);
    }
    // Candidates: offsets from `min` whose bits from `hi` up equal
    // `prefix`; `rank` is the wanted rank among them. Each pass counts the
    // next (up to) 16 bits below `hi`.
    let range = (max - min) as u64;
    let (mut rank, mut prefix, mut candidates) = (n / 2, 0u64, n);
    let mut hi = 64 - range.leading_zeros();
    loop {
        let in_prefix = |o: u64| hi >= 64 || o >> hi == prefix;
        let offsets = || values().map(|x| (x - min) as u64).filter(|&o| in_prefix(o));
        if candidates <= SMALL {
            let mut v: Vec<u64> = offsets().collect();
            let (_, m, _) = v.select_nth_unstable(rank as usize);
            return Some(min + *m as i64);
        }
        let lo = hi.saturating_sub(16);
        let mask = (1u64 << (hi - lo)) - 1;
        let mut counts = vec![0u64; 1 << (hi - lo)];
        for o in offsets() {
            counts[((o >> lo) & mask) as usize] += 1;
        }
        let mut digit = 0;
        while rank >= counts[digit] {
            rank -= counts[digit];
            digit += 1;
        }
        candidates = counts[digit];
        prefix = (prefix << (hi - lo)) | digit as u64;
        hi = lo;
        if hi == 0 {
            return Some(min + prefix as i64);
        }
    }
}

fn three_significant_digits(p: i64) -> i64 {
    let digits = p.max(1).ilog10();
    if digits < 3 {
        return p;
    }
    let mag = 10i64.pow(digits - 2);
    ((p + mag / 2) / mag * mag).max(1)
}

/// Names in `all` close to `name` (same after lower-casing, or within edit
/// distance 2), for "did you mean" hints.
pub fn near_names(name: &str, all: &[String]) -> Vec<String> {
    let lname = name.to_lowercase();
    let mut out: Vec<(usize, &String)> = all
        .iter()
        .filter_map(|t| {
            let d = edit_distance(&lname, &t.to_lowercase());
            (d <= 2.max(name.len() / 5)).then_some((d, t))
        })
        .collect();
    out.sort();
    out.into_iter().take(3).map(|(_, t)| t.clone()).collect()
}

fn edit_distance(a: &str, b: &str) -> usize {
    let b: Vec<char> = b.chars().collect();
    let mut prev: Vec<usize> = (0..=b.len()).collect();
    for (i, ca) in a.chars().enumerate() {
        let mut cur = vec![i + 1; b.len() + 1];
        for (j, cb) in b.iter().enumerate() {
            cur[j + 1] = (prev[j] + usize::from(ca != *cb)).min(prev[j + 1] + 1).min(cur[j] + 1);
        }
        prev = cur;
    }
    prev[b.len()]
}

/// Format ns since the epoch as an RFC 3339 UTC string (`2024-01-01T00:00:00Z`,
/// with sub-second digits only when non-zero).
pub fn rfc3339(t_ns: i64) -> String {
    let dt = chrono::DateTime::from_timestamp_nanos(t_ns);
    dt.to_rfc3339_opts(chrono::SecondsFormat::AutoSi, true)
}

/// A duration as the command line takes it (`90s`, `5min`, `2h`), whole
/// seconds, at least 1 s.
pub fn flag_duration(secs: f64) -> String {
    let s = (secs.round() as i64).max(1);
    if s % 3600 == 0 {
        format!("{}h", s / 3600)
    } else if s % 60 == 0 {
        format!("{}min", s / 60)
    } else {
        format!("{s}s")
    }
}

/// `2 h 13 min`, `45 s`, `3 d 4 h`.
pub fn human_duration(secs: f64) -> String {
    let s = secs.round() as i64;
    let (d, h, m, sec) = (s / 86_400, s % 86_400 / 3_600, s % 3_600 / 60, s % 60);
    match (d, h, m) {
        (0, 0, 0) if secs < 1.0 && secs > 0.0 => format!("{:.0} ms", secs * 1e3),
        (0, 0, 0) => format!("{sec} s"),
        (0, 0, _) => format!("{m} min {sec} s"),
        (0, _, _) => format!("{h} h {m} min"),
        _ => format!("{d} d {h} h"),
    }
}

/// Parse an RFC 3339 time to ns since the epoch.
pub fn parse_rfc3339(s: &str) -> Option<i64> {
    chrono::DateTime::parse_from_rfc3339(s).ok()?.timestamp_nanos_opt()
}

/// Column `x` with its invalid samples bridged by straight lines between the
/// valid neighbours (held flat before the first and after the last valid
/// sample), and how many samples were bridged; `None` when none is valid.
/// For diagnostics that need a gap-free signal and report what they filled.
pub fn bridge_gaps(x: &[f64], valid: &[bool]) -> Option<(Vec<f64>, usize)> {
    let first = valid.iter().position(|&v| v)?;
    let mut out = x.to_vec();
    let mut filled = first;
    out[..first].fill(x[first]);
    let mut last = first;
    for k in first + 1..x.len() {
        if valid[k] {
            if k > last + 1 {
                let (a, b) = (x[last], x[k]);
                for (j, o) in out.iter_mut().enumerate().take(k).skip(last + 1) {
                    *o = a + (b - a) * (j - last) as f64 / (k - last) as f64;
                }
                filled += k - last - 1;
            }
            last = k;
        }
    }
    filled += x.len() - last - 1;
    let tail = x[last];
    out[last + 1..].fill(tail);
    Some((out, filled))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn series(tag: &str, t: &[i64], v: &[f64]) -> TagSeries {
        TagSeries {
            tag: tag.into(),
            t_ns: t.to_vec(),
            value: v.to_vec(),
            quality: vec![Quality::Good; t.len()],
            status: Vec::new(),
            unit: None,
        }
    }

    #[test]
    fn gaps_are_bridged_by_straight_lines_and_counted() {
        let x = [f64::NAN, 1.0, f64::NAN, f64::NAN, 4.0, f64::NAN];
        let v = [false, true, false, false, true, false];
        let (y, n) = bridge_gaps(&x, &v).unwrap();
        assert_eq!(y, vec![1.0, 1.0, 2.0, 3.0, 4.0, 4.0]);
        assert_eq!(n, 4);
        assert!(bridge_gaps(&x, &[false; 6]).is_none());
    }

    #[test]
    fn jitter_snaps_and_gaps_stay_gaps() {
        let s = series("a", &[0, 1_020, 1_990, 5_000], &[1.0, 2.0, 3.0, 4.0]);
        let log = RawLog { series: vec![s], ..Default::default() };
        let f = TagFrame::align(&log, &AlignOptions::default()).unwrap();
        assert_eq!(f.period_ns, 1_020);
        let f = TagFrame::align(&log, &AlignOptions { period_ns: Some(1_000), ..Default::default() }).unwrap();
        assert_eq!(f.len, 6);
        assert_eq!(f.valid[0], vec![true, true, true, false, false, true]);
        assert_eq!(f.columns[0][2], 3.0);
        assert!(f.columns[0][3].is_nan());
        assert_eq!(f.gaps(0), vec![3..5]);
    }

    #[test]
    fn hold_fills_only_up_to_its_limit() {
        let s = series("a", &[0, 4_000], &[1.0, 2.0]);
        let log = RawLog { series: vec![s], ..Default::default() };
        let opts = AlignOptions { period_ns: Some(1_000), hold_ns: 2_000, ..Default::default() };
        let f = TagFrame::align(&log, &opts).unwrap();
        assert_eq!(f.valid[0], vec![true, true, true, false, true]);
        assert_eq!(f.stats[0].held, 2);
    }

    /// A tag stored on change is held across its usual holes and across a
    /// long one while another tag was stored, not across an outage; a
    /// state across any hole; a rule of the user's wins over both.
    #[test]
    fn stored_on_change_tags_and_states_are_held_but_not_outages() {
        let at = |ks: Vec<i64>| ks.into_iter().map(|k| k * 1_000).collect::<Vec<i64>>();
        // a: every point but an outage 150..170, where every tag is silent.
        let a = at((0..200).filter(|k| !(150..170).contains(k)).collect());
        // b: on change, a sample every third point (holes of 2), none over
        // 58..90 (a steady stretch: a was stored), and around the outage.
        let b =
            at((0..200).filter(|k| (k % 3 == 0 || *k == 149 || *k == 170) && !(58..90).contains(k) && !(150..170).contains(k)).collect());
        // m: a mode written at 0 and 100.
        let m = at(vec![0, 100]);
        let v = |t: &[i64]| t.iter().map(|&t| t as f64).collect::<Vec<f64>>();
        let log = RawLog { series: vec![series("a", &a, &v(&a)), series("b", &b, &v(&b)), series("m", &m, &v(&m))], ..Default::default() };
        let auto = AlignOptions { period_ns: Some(1_000), hold_stored_on_change: true, state_tags: vec!["m".into()], ..Default::default() };
        let f = TagFrame::align(&log, &auto).unwrap();
        assert_eq!(f.stats[0].auto_hold, None, "a regular tag's outage stays");
        assert!((150..170).all(|k| !f.valid[0][k]));
        let hb = f.stats[1].auto_hold.unwrap();
        assert_eq!((hb.state, hb.usual, hb.longest), (false, 2, 32));
        assert!((0..200).filter(|k| !(150..170).contains(k)).all(|k| f.valid[1][k]), "{:?}", f.valid[1]);
        assert!((150..170).all(|k| !f.valid[1][k]), "b's hole in the outage stays");
        assert_eq!(f.columns[1][89], 57_000.0, "held from the last sample");
        // m up to the outage: its value after it is not known.
        let hm = f.stats[2].auto_hold.unwrap();
        assert!(hm.state && f.valid[2][..150].iter().all(|&ok| ok) && !f.valid[2][150..].iter().any(|&ok| ok));
        assert_eq!(f.columns[2][99], 0.0);
        assert_eq!(f.columns[2][149], 100_000.0);
        // Without the option nothing is filled.
        let f = TagFrame::align(&log, &AlignOptions { period_ns: Some(1_000), ..Default::default() }).unwrap();
        assert!(f.stats.iter().all(|s| s.auto_hold.is_none()));
        // A rule for the tag, or one for every tag, is the user's choice; a
        // state is held whatever the rule for every tag says.
        let own = AlignOptions { hold_tags: vec![("b".into(), 0), ("m".into(), 0)], ..auto.clone() };
        let f = TagFrame::align(&log, &own).unwrap();
        assert!(f.stats.iter().all(|s| s.auto_hold.is_none()));
        let every = AlignOptions { hold_ns: 1_000, ..auto.clone() };
        let f = TagFrame::align(&log, &every).unwrap();
        assert!(f.stats[1].auto_hold.is_none() && f.stats[1].held > 0);
        assert!(f.stats[2].auto_hold.is_some());
        let (g, _) = TagFrame::align_owned(log.clone(), &auto).unwrap();
        assert_eq!(format!("{g:?}"), format!("{:?}", TagFrame::align(&log, &auto).unwrap()));
        // With no tag sampled regularly (a sampled at 4 points in 5), silence
        // is no outage: a hole is held where another tag was stored in it,
        // and one where none was stays.
        let a = at((0..200).filter(|k| k % 5 != 0 && !(150..170).contains(k)).collect());
        let log = RawLog { series: vec![series("a", &a, &v(&a)), series("b", &b, &v(&b)), series("m", &m, &v(&m))], ..Default::default() };
        let f = TagFrame::align(&log, &auto).unwrap();
        assert!(f.valid[2].iter().all(|&ok| ok), "m across the silence, others stored in its hole");
        assert!((150..170).all(|k| !f.valid[1][k]), "b's hole where no tag was stored stays");
    }

    #[test]
    fn collision_keeps_nearer_sample() {
        let s = series("a", &[0, 900, 1_200], &[1.0, 2.0, 3.0]);
        let log = RawLog { series: vec![s], ..Default::default() };
        let f = TagFrame::align(&log, &AlignOptions { period_ns: Some(1_000), ..Default::default() }).unwrap();
        assert_eq!(f.columns[0][1], 2.0);
        assert_eq!(f.stats[0].collisions, 1);
    }

    #[test]
    fn order_errors_name_the_sample() {
        let mut s = series("LC1.pv", &[0, 2, 1], &[1.0, 2.0, 3.0]);
        let e = s.check_order(false).unwrap_err();
        assert!(matches!(e, Error::BackwardsTimestamp { index: 2, .. }), "{e}");
        s.check_order(true).unwrap();
        assert_eq!(s.t_ns, vec![0, 1, 2]);
        let mut d = series("x", &[0, 1, 1], &[1.0, 2.0, 3.0]);
        assert!(matches!(d.check_order(false).unwrap_err(), Error::DuplicateTimestamp { index: 2, .. }));
        d.check_order(true).unwrap();
        assert_eq!(d.value, vec![1.0, 3.0]);
    }

    #[test]
    fn inferred_period_and_origin_are_round() {
        let t: Vec<i64> = (0..100).map(|k| 1_000_000_000_000 + k * 1_000_000_000 + [3_541, -2_007, 811][k as usize % 3]).collect();
        let s = series("a", &t, &vec![1.0; 100]);
        let f = TagFrame::align(&RawLog { series: vec![s], ..Default::default() }, &AlignOptions::default()).unwrap();
        assert_eq!(f.period_ns, 1_000_000_000);
        assert_eq!(f.start_ns, 1_000_000_000_000);
        assert_eq!(f.len, 100);
        assert!(f.valid[0].iter().all(|&v| v));
        assert_eq!(three_significant_digits(60_000_213_000), 60_000_000_000);
        assert_eq!(three_significant_digits(250_000_001), 250_000_000);
        assert_eq!(three_significant_digits(7), 7);
    }

    /// The radix selection gives what sorting gives, through every pass
    /// (small candidate sets, wide and narrow ranges, ties).
    #[test]
    fn median_matches_sorting() {
        use rand::{Rng, SeedableRng};
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
        let cases: Vec<Vec<i64>> = vec![
            vec![5],
            vec![3, 3, 3],
            vec![1, i64::MAX],
            (0..3_000_000).map(|_| 1_000_000_000 + rng.random_range(-5_000..5_000)).collect(),
            (0..2_500_000).map(|_| rng.random_range(1..i64::MAX)).collect(),
            (0..2_100_000).map(|k| if k % 7 == 0 { 3_600_000_000_000 } else { 1_000 + k % 3 }).collect(),
        ];
        for v in cases {
            let mut sorted = v.clone();
            sorted.sort_unstable();
            assert_eq!(median_low(|| v.iter().copied()), Some(sorted[v.len() / 2]), "{} values", v.len());
        }
        assert_eq!(median_low(|| std::iter::empty()), None);
    }

    #[test]
    fn align_owned_is_align() {
        let t: Vec<i64> = (0..500).map(|k| k * 1_000 + [0, 13, -40][k as usize % 3]).collect();
        let mut log = RawLog::default();
        log.series.push(series("a", &t, &t.iter().map(|&x| x as f64).collect::<Vec<_>>()));
        log.series.push(series("b", &t[100..300], &vec![2.0; 200]));
        log.series[1].quality[7] = Quality::Bad;
        log.source.format = "x".into();
        let opts = AlignOptions { period_ns: None, hold_ns: 3_000, ..Default::default() };
        let f = TagFrame::align(&log, &opts).unwrap();
        let (g, source) = TagFrame::align_owned(log.clone(), &opts).unwrap();
        // NaN != NaN: compare what they print.
        assert_eq!(format!("{f:?}"), format!("{g:?}"));
        assert_eq!(source, log.source);
    }

    #[test]
    fn rfc3339_round_trip() {
        let t = 1_700_000_000_123_000_000;
        assert_eq!(parse_rfc3339(&rfc3339(t)), Some(t));
        assert_eq!(rfc3339(0), "1970-01-01T00:00:00Z");
    }
}
