//! Rows on the recording's two timelines ([`TIME_TIMELINE`],
//! [`SAMPLE_TIMELINE`]) and the calls that send them: scalar columns in
//! chunks of [`RerunOptions::chunk_rows`](super::RerunOptions::chunk_rows),
//! text and state columns, per-sample series with breaks, static styles.
//! Every writer of the sink sends through these.

use rerun::components::{AggregationPolicy, InterpolationMode};
use rerun::{EntityPath, Scalars, SerializedComponentColumn, SeriesLines, StateChange, TextLog, TimeColumn};

use super::stream::rerun_err;
use super::style::{Style, lines};
use super::{EntityKind, RerunSink};
use crate::error::Result;
use crate::frame::TagFrame;

/// Name of the timeline holding the log's own time (timestamps, ns).
pub const TIME_TIMELINE: &str = "time";
/// Name of the timeline holding the grid index `k` (sequence).
pub const SAMPLE_TIMELINE: &str = "sample";

/// Rows of one entity being built: both timelines plus per-row batch length.
#[derive(Default)]
pub(super) struct Rows {
    pub(super) time_ns: Vec<i64>,
    pub(super) sample: Vec<i64>,
}

impl Rows {
    pub(super) fn push(&mut self, frame: &TagFrame, k: usize) {
        self.time_ns.push(frame.start_ns + k as i64 * frame.period_ns);
        self.sample.push(k as i64);
    }
    pub(super) fn len(&self) -> usize {
        self.sample.len()
    }
    fn take_index(&mut self) -> [TimeColumn; 2] {
        [
            TimeColumn::new_timestamp_nanos_since_epoch(TIME_TIMELINE, std::mem::take(&mut self.time_ns)),
            TimeColumn::new_sequence(SAMPLE_TIMELINE, std::mem::take(&mut self.sample)),
        ]
    }
}

impl RerunSink {
    /// Count `values` rows in one chunk at `path` (a static or single log call).
    pub(super) fn count(&mut self, path: &EntityPath, kind: EntityKind, values: usize) {
        let e = self.entry(path, kind, None);
        e.values += values;
        e.chunks += 1;
    }

    /// Static `SeriesLines` of a series: name, width, colour, stepped, shown.
    pub(super) fn style(&self, path: &EntityPath, s: &Style) -> Result<()> {
        let mut lines = SeriesLines::new()
            .with_names([s.name.as_str()])
            .with_widths([s.width])
            // Min/max keeps spikes and oscillation peaks visible when zoomed out.
            .with_aggregation_policy(AggregationPolicy::MinMax);
        if let Some(c) = s.color {
            lines = lines.with_colors([c]);
        }
        if s.step {
            lines = lines.with_interpolation_mode(InterpolationMode::StepAfter);
        }
        if !s.visible {
            lines = lines.with_visible_series([false]);
        }
        self.rec.log_static(path.clone(), &lines).map_err(rerun_err)
    }

    pub(super) fn send_scalars(
        &self,
        paths: &[EntityPath],
        rows: &mut Rows,
        values: &mut Vec<f64>,
        lengths: &mut Vec<usize>,
    ) -> Result<()> {
        let index = rows.take_index();
        let cols: Vec<SerializedComponentColumn> =
            Scalars::new(std::mem::take(values)).columns(std::mem::take(lengths)).map_err(rerun_err)?.collect();
        for path in paths {
            self.rec.send_columns(path.clone(), index.clone(), cols.clone()).map_err(rerun_err)?;
        }
        Ok(())
    }

    /// Text entries at grid indices `ks`.
    pub(super) fn send_text(&mut self, frame: &TagFrame, path: &EntityPath, entries: &[(usize, String, &'static str)]) -> Result<()> {
        for batch in entries.chunks(self.opts.chunk_rows) {
            let mut rows = Rows::default();
            for (k, _, _) in batch {
                rows.push(frame, *k);
            }
            let log = TextLog::update_fields()
                .with_many_text(batch.iter().map(|(_, t, _)| t.as_str()))
                .with_many_level(batch.iter().map(|(_, _, l)| *l));
            let cols = log.columns_of_unit_batches().map_err(rerun_err)?;
            self.rec.send_columns(path.clone(), rows.take_index(), cols).map_err(rerun_err)?;
            let e = self.entry(path, EntityKind::TextLog, None);
            e.values += batch.len();
            e.chunks += 1;
        }
        Ok(())
    }

    /// State changes `(k, state)`; an empty state is a reset (a gap in the
    /// lane).
    pub(super) fn send_states(&mut self, frame: &TagFrame, path: &EntityPath, changes: &[(usize, &str)]) -> Result<()> {
        for batch in changes.chunks(self.opts.chunk_rows) {
            let mut rows = Rows::default();
            for (k, _) in batch {
                rows.push(frame, *k);
            }
            let cols = StateChange::new().with_state(batch.iter().map(|(_, s)| *s)).columns_of_unit_batches().map_err(rerun_err)?;
            self.rec.send_columns(path.clone(), rows.take_index(), cols).map_err(rerun_err)?;
            let resets = batch.iter().filter(|(_, s)| s.is_empty()).count();
            let e = self.entry(path, EntityKind::State, None);
            e.values += batch.len() - resets;
            e.breaks += resets;
            e.chunks += 1;
        }
        Ok(())
    }

    /// A series whose value `i` belongs to sample `sample(i)`; `None`s break
    /// the line.
    pub(super) fn send_series(
        &mut self,
        frame: &TagFrame,
        path: &EntityPath,
        values: &[Option<f64>],
        sample: impl Fn(usize) -> usize,
    ) -> Result<()> {
        let (mut rows, mut vals, mut lengths) = (Rows::default(), Vec::new(), Vec::new());
        let (mut n, mut breaks, mut chunks, mut prev) = (0, 0, 0, false);
        for (i, v) in values.iter().enumerate() {
            let k = sample(i).min(frame.len.saturating_sub(1));
            match v.filter(|x| x.is_finite()) {
                Some(x) => {
                    rows.push(frame, k);
                    vals.push(x);
                    lengths.push(1);
                    n += 1;
                    prev = true;
                }
                None if prev => {
                    rows.push(frame, k);
                    lengths.push(0);
                    breaks += 1;
                    prev = false;
                }
                None => {}
            }
            if rows.len() >= self.opts.chunk_rows {
                self.send_scalars(std::slice::from_ref(path), &mut rows, &mut vals, &mut lengths)?;
                chunks += 1;
            }
        }
        if rows.len() > 0 {
            self.send_scalars(std::slice::from_ref(path), &mut rows, &mut vals, &mut lengths)?;
            chunks += 1;
        }
        let e = self.entry(path, EntityKind::Scalars, None);
        e.values += n;
        e.breaks += breaks;
        e.chunks += chunks;
        Ok(())
    }

    /// Static line style: legend name, colour, width.
    pub(super) fn line_style(&self, path: &EntityPath, name: &str, color: [u8; 3], width: f32) -> Result<()> {
        self.rec.log_static(path.clone(), &lines(name, color, width)).map_err(rerun_err)
    }

    /// Set both timelines to grid index `k` for the next `log` calls.
    pub(super) fn at_sample(&self, frame: &TagFrame, k: usize) {
        self.rec.set_time_sequence(SAMPLE_TIMELINE, k as i64);
        self.rec.set_timestamp_nanos_since_epoch(TIME_TIMELINE, frame.time_ns(k));
    }
}
