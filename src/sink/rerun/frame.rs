//! The aligned tags in the recording: every column of the frame at each
//! path the plan gives it (valid samples, a break at each gap, repeats left
//! out), constants as flat lines, and for long frames the min/max overview
//! under `overview/…`.

use std::collections::BTreeMap;

use rerun::EntityPath;

use super::columns::Rows;
use super::plan::{Source, plan};
use super::{EntityKind, REPEAT_ANCHOR, RerunSink, paths};
use crate::error::Result;
use crate::frame::TagFrame;
use crate::plant::Plant;

impl RerunSink {
    /// Write the aligned tags; `plant` (when given) says where each tag goes
    /// and how it is drawn.
    pub(super) fn log_frame(&mut self, frame: &TagFrame, plant: Option<&Plant>) -> Result<()> {
        let plan = plan(frame, plant);
        if frame.len > self.frame_len {
            self.frame_len = frame.len;
            self.period_ns = frame.period_ns;
        }
        // One pass per column, to every path that shows it.
        let mut by_column: BTreeMap<usize, Vec<usize>> = BTreeMap::new();
        for (i, s) in plan.series.iter().enumerate() {
            self.style(&s.path, &s.style)?;
            if let Source::Tag(j) = s.source {
                by_column.entry(j).or_default().push(i);
            }
        }
        let overview = self.opts.overview_for(frame.len);
        for (i, s) in plan.series.iter().enumerate() {
            let ov = paths::overview(&s.path);
            if overview {
                self.style(&ov, &s.style)?;
            }
            match s.source {
                Source::Tag(j) => {
                    // Send when meeting the column's first series.
                    if by_column.get(&j).and_then(|v| v.first()) == Some(&i) {
                        let paths: Vec<EntityPath> = by_column[&j].iter().map(|&i| plan.series[i].path.clone()).collect();
                        let tag = s.tag.as_deref().unwrap_or_default();
                        self.send_tag(frame, j, &paths, tag)?;
                        if overview {
                            self.send_overview(frame, j, &paths, tag)?;
                        }
                    }
                }
                Source::Const(v) => {
                    self.send_const(frame, &s.path, v)?;
                    if overview {
                        self.send_const(frame, &ov, v)?;
                    }
                }
            }
        }
        self.overview |= overview;
        // Keep the summary in plan order (send_tag registered all paths of a
        // column at once).
        // (overview entities after all the tags).
        let mut order: BTreeMap<String, usize> = BTreeMap::new();
        for p in plan.series.iter().map(|s| s.path.clone()).chain(plan.series.iter().map(|s| paths::overview(&s.path))) {
            let i = order.len();
            order.entry(p.to_string()).or_insert(i);
        }
        self.summary.entities.sort_by_key(|e| order.get(&e.path).copied().unwrap_or(usize::MAX));
        self.summary.missing_tags.extend(plan.missing);
        self.groups.extend(plan.groups);
        self.on_from_tag.extend(plan.on_from_tag);
        self.other_tags |= plan.other_tags;
        Ok(())
    }

    /// Column `j` of `frame` to every path in `paths`: valid samples as
    /// values (but not those inside a run of repeats, unless
    /// [`RerunOptions::keep_repeats`](super::RerunOptions::keep_repeats)), an empty row at the start of each
    /// invalid run.
    fn send_tag(&mut self, frame: &TagFrame, j: usize, paths: &[EntityPath], tag: &str) -> Result<()> {
        let (col, valid) = (&frame.columns[j], &frame.valid[j]);
        let n = frame.len.min(col.len()).min(valid.len());
        let ok = |k: usize| valid[k] && col[k].is_finite();
        let (mut rows, mut values, mut lengths) = (Rows::default(), Vec::new(), Vec::new());
        let (mut n_values, mut n_breaks, mut n_repeats, mut chunks) = (0, 0, 0, 0);
        let mut prev_ok = false;
        for k in 0..n {
            let x = col[k];
            let ok_k = ok(k);
            // Bit for bit, so that 0.0 and -0.0 (or two NaN payloads) stay apart.
            let repeat = !self.opts.keep_repeats
                && ok_k
                && prev_ok
                && k + 1 < n
                && k % REPEAT_ANCHOR != 0
                && ok(k + 1)
                && col[k - 1].to_bits() == x.to_bits()
                && col[k + 1].to_bits() == x.to_bits();
            if repeat {
                n_repeats += 1;
            } else if ok_k {
                rows.push(frame, k);
                values.push(x);
                lengths.push(1);
                n_values += 1;
            } else if prev_ok {
                rows.push(frame, k);
                lengths.push(0);
                n_breaks += 1;
            }
            prev_ok = ok_k;
            if rows.len() >= self.opts.chunk_rows {
                self.send_scalars(paths, &mut rows, &mut values, &mut lengths)?;
                chunks += 1;
            }
        }
        if rows.len() > 0 {
            self.send_scalars(paths, &mut rows, &mut values, &mut lengths)?;
            chunks += 1;
        }
        for path in paths {
            let e = self.entry(path, EntityKind::Scalars, Some(tag));
            e.values += n_values;
            e.breaks += n_breaks;
            e.repeats += n_repeats;
            e.chunks += chunks;
        }
        Ok(())
    }

    /// The min/max overview of column `j` to `overview/<path>` for every
    /// path in `paths`: the frame cut into [`RerunOptions::overview_buckets`]
    /// buckets of equal length; per bucket, its smallest and largest valid
    /// value at their own samples (one row when they are the same sample);
    /// a bucket without a valid sample breaks the line. Values stay exact;
    /// gaps shorter than a bucket are bridged.
    fn send_overview(&mut self, frame: &TagFrame, j: usize, paths: &[EntityPath], tag: &str) -> Result<()> {
        let (col, valid) = (&frame.columns[j], &frame.valid[j]);
        let n = frame.len.min(col.len()).min(valid.len());
        let width = n.div_ceil(self.opts.overview_buckets.max(1)).max(1);
        let (mut rows, mut values, mut lengths) = (Rows::default(), Vec::new(), Vec::new());
        let (mut n_values, mut n_breaks, mut chunks) = (0, 0, 0);
        let mut prev_ok = false;
        for start in (0..n).step_by(width) {
            let end = (start + width).min(n);
            let (mut lo, mut hi): (Option<usize>, Option<usize>) = (None, None);
            for k in start..end {
                let x = col[k];
                if !(valid[k] && x.is_finite()) {
                    continue;
                }
                if lo.is_none_or(|i| x < col[i]) {
                    lo = Some(k);
                }
                if hi.is_none_or(|i| x > col[i]) {
                    hi = Some(k);
                }
            }
            match (lo, hi) {
                (Some(a), Some(b)) => {
                    let (first, second) = (a.min(b), a.max(b));
                    for k in if first == second { vec![first] } else { vec![first, second] } {
                        rows.push(frame, k);
                        values.push(col[k]);
                        lengths.push(1);
                        n_values += 1;
                        if rows.len() >= self.opts.chunk_rows {
                            self.send_scalars_to_overview(paths, &mut rows, &mut values, &mut lengths)?;
                            chunks += 1;
                        }
                    }
                    prev_ok = true;
                }
                _ if prev_ok => {
                    rows.push(frame, start);
                    lengths.push(0);
                    n_breaks += 1;
                    prev_ok = false;
                }
                _ => {}
            }
            if rows.len() >= self.opts.chunk_rows {
                self.send_scalars_to_overview(paths, &mut rows, &mut values, &mut lengths)?;
                chunks += 1;
            }
        }
        if rows.len() > 0 {
            self.send_scalars_to_overview(paths, &mut rows, &mut values, &mut lengths)?;
            chunks += 1;
        }
        for path in paths {
            let e = self.entry(&paths::overview(path), EntityKind::Scalars, Some(tag));
            e.values += n_values;
            e.breaks += n_breaks;
            e.chunks += chunks;
        }
        Ok(())
    }

    fn send_scalars_to_overview(&self, of: &[EntityPath], rows: &mut Rows, values: &mut Vec<f64>, lengths: &mut Vec<usize>) -> Result<()> {
        let targets: Vec<EntityPath> = of.iter().map(paths::overview).collect();
        self.send_scalars(&targets, rows, values, lengths)
    }

    /// A constant as a horizontal line over the whole frame (two rows).
    fn send_const(&mut self, frame: &TagFrame, path: &EntityPath, v: f64) -> Result<()> {
        if frame.len == 0 {
            return Ok(());
        }
        let mut rows = Rows::default();
        let ks: Vec<usize> = if frame.len == 1 { vec![0] } else { vec![0, frame.len - 1] };
        for &k in &ks {
            rows.push(frame, k);
        }
        let mut values = vec![v; ks.len()];
        let mut lengths = vec![1; ks.len()];
        self.send_scalars(std::slice::from_ref(path), &mut rows, &mut values, &mut lengths)?;
        let e = self.entry(path, EntityKind::Scalars, None);
        e.values += ks.len();
        e.chunks += 1;
        Ok(())
    }
}
