//! The default layout (blueprint): the **Tags** tab (state lanes, a column
//! per loop, a grid per MPC application, other tags, events), the
//! **Overview** tab of long frames, and the diagnostics' tabs beside them
//! ([`super::oscillation`], [`super::validation`], [`super::audit`] each
//! build their own). Sent once, by [`RerunSink::finish`].

use rerun::blueprint::components::{LinkAxis, PanelState, PlayState};
use rerun::blueprint::{
    Blueprint, BlueprintActivation, BlueprintPanel, ContainerLike, Grid, SelectionPanel, StateTimelineView, Tabs, TextLogView, TimePanel,
    TimeSeriesView, Vertical,
};
use rerun::external::re_sdk_types::blueprint::archetypes::{PlotLegend, TextLogColumns, TimeAxis};
use rerun::external::re_sdk_types::blueprint::datatypes::{TextLogColumn, TextLogColumnKind, TimelineColumn};
use rerun::log::LogMsg;
use rerun::{EntityPath, RecordingStreamBuilder};

use super::plan::ViewSpec;
use super::stream::rerun_err;
use super::{RerunSink, TIME_TIMELINE, paths};
use crate::error::{Error, Result};

/// What [`RerunSink::send_blueprint`] adds to a view, beyond what the SDK's
/// blueprint builder can set.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) enum ViewExtra {
    /// A time-series view: its time axis, and whether it shows a legend.
    Plot { legend: bool },
    /// A time-series view of the overview: the whole log, and whether it
    /// shows a legend.
    Overview { legend: bool },
    /// A text-log view: level and text columns (no entity path), with the
    /// time column or without it.
    Log { time: bool },
}

impl RerunSink {
    /// The default layout, sent as a blueprint that is made active.
    ///
    /// The SDK's `Blueprint` builder has no setter for a view's time axis, and
    /// the viewer's own default shows ±30 s around the time cursor, which
    /// hides almost all of a replay. So the blueprint is rendered into a
    /// memory stream, a `TimeAxis` (whole frame, or a window for long
    /// frames) is added for every time-series view (and a hidden
    /// `PlotLegend` where the title names the one series), `TextLogColumns`
    /// for the text-log views that ask for them ([`ViewExtra`]), and the
    /// lot goes to the recording stream as one blueprint.
    pub(super) fn send_blueprint(&self) -> Result<()> {
        let (blueprint, plots) = self.blueprint();
        let app = self.rec.store_info().map(|i| i.application_id().clone()).unwrap_or_else(rerun::ApplicationId::unknown);
        let (mem, storage) = RecordingStreamBuilder::new(app)
            .blueprint()
            .recording_id(format!("{}-layout", self.summary.recording_id))
            .memory()
            .map_err(rerun_err)?;
        blueprint.send(&mem, BlueprintActivation { make_active: true, make_default: true }).map_err(rerun_err)?;
        // A global link would make the viewer ignore `view_range` and fall back
        // to its ±30 s window, so plots zoom independently.
        let axis = TimeAxis::new().with_link(LinkAxis::Independent).with_view_range(self.plot_range());
        let whole = TimeAxis::new().with_link(LinkAxis::Independent).with_view_range(rerun::datatypes::TimeRange::EVERYTHING);
        mem.set_time_sequence("blueprint", 0);
        let no_legend = PlotLegend::new().with_visible(false);
        for (view, extra) in &plots {
            match *extra {
                ViewExtra::Plot { legend } | ViewExtra::Overview { legend } => {
                    let axis = if matches!(extra, ViewExtra::Overview { .. }) { &whole } else { &axis };
                    mem.log(paths::view_time_axis(view), axis).map_err(rerun_err)?;
                    if !legend {
                        mem.log(paths::view_legend(view), &no_legend).map_err(rerun_err)?;
                    }
                }
                ViewExtra::Log { time } => {
                    // Level and text; the entity path column only narrows the text.
                    let column = |kind, visible: bool| TextLogColumn { kind, visible: visible.into() };
                    let columns = TextLogColumns::new()
                        .with_timeline_columns([TimelineColumn { timeline: TIME_TIMELINE.into(), visible: time.into() }])
                        .with_text_log_columns([
                            column(TextLogColumnKind::EntityPath, false),
                            column(TextLogColumnKind::LogLevel, true),
                            column(TextLogColumnKind::Body, true),
                        ]);
                    mem.log(paths::view_text_log_columns(view), &columns).map_err(rerun_err)?;
                }
            }
        }
        mem.flush_blocking().map_err(rerun_err)?;
        let msgs = storage.take();
        let Some(cmd) = msgs.iter().find_map(|m| match m {
            LogMsg::BlueprintActivationCommand(c) => Some(c.clone()),
            _ => None,
        }) else {
            return Err(Error::Rerun("the layout produced no blueprint".into()));
        };
        let own = mem.store_info().map(|i| i.store_id);
        let mut out = Vec::with_capacity(msgs.len());
        for mut m in msgs {
            match &m {
                LogMsg::BlueprintActivationCommand(_) => continue,
                LogMsg::SetStoreInfo(i) if Some(&i.info.store_id) == own.as_ref() => continue,
                _ => {}
            }
            m.set_store_id(cmd.blueprint_id.clone());
            out.push(m);
        }
        self.rec.send_blueprint(out, cmd);
        Ok(())
    }

    /// The time axis of every plot: the whole frame up to
    /// [`RerunOptions::full_view_samples`] samples, else that many samples
    /// around the time cursor.
    fn plot_range(&self) -> rerun::datatypes::TimeRange {
        if self.frame_len <= self.opts.full_view_samples {
            rerun::datatypes::TimeRange::EVERYTHING
        } else {
            let half = (self.opts.full_view_samples / 2) as i64;
            rerun::datatypes::TimeRange::from_cursor_plus_minus(half.saturating_mul(self.period_ns.max(1)))
        }
    }

    /// The **Tags** tab (`overview == false`), or the **Overview** tab: the
    /// same plots showing the `overview/…` series over the whole log.
    fn tag_layout(&self, plots: &mut Vec<(EntityPath, ViewExtra)>, overview: bool) -> ContainerLike {
        let mut plot = |v: TimeSeriesView, legend: bool| -> ContainerLike {
            let c = ContainerLike::from(v);
            if let ContainerLike::View(v) = &c {
                plots.push((v.blueprint_path(), if overview { ViewExtra::Overview { legend } } else { ViewExtra::Plot { legend } }));
            }
            c
        };
        let at = |p: &EntityPath| if overview { paths::overview(p) } else { p.clone() };
        let mut rows: Vec<ContainerLike> = Vec::new();
        let mut shares: Vec<f32> = Vec::new();
        let lanes = self.state_paths.len() + self.quality_lanes;
        if lanes > 0 {
            let mut contents: Vec<String> = self.state_paths.iter().map(paths::include).collect();
            if self.quality_lanes > 0 {
                contents.push(paths::include_subtree(&paths::quality_root()));
            }
            rows.push(StateTimelineView::new("Operating periods").with_contents(contents).into());
            // Enough height for about five lanes; more scroll.
            shares.push(0.6 + 0.5 * lanes.min(5) as f32);
        }
        let mut loops: Vec<ContainerLike> = Vec::new();
        let mut apps: Vec<(ContainerLike, usize)> = Vec::new();
        for g in &self.groups {
            let specs: Vec<&ViewSpec> = g
                .views
                .iter()
                // The state lanes show on/off better than the status line.
                .filter(|v| v.children != [paths::role::ON] || self.state_paths.is_empty())
                .collect();
            let views: Vec<ContainerLike> = specs
                .iter()
                .map(|v| {
                    let contents: Vec<String> = if v.children.is_empty() {
                        vec![paths::ORIGIN_SUBTREE.to_string()]
                    } else {
                        v.children.iter().map(|c| paths::include_child(c)).collect()
                    };
                    plot(TimeSeriesView::new(v.name.clone()).with_origin(at(&v.origin)).with_contents(contents), v.legend)
                })
                .collect();
            if views.is_empty() {
                continue;
            }
            if g.mpc {
                // Two rows up to eight plots, then four columns.
                let columns = views.len().div_ceil(2).clamp(1, 4) as u32;
                let rows_n = views.len().div_ceil(columns as usize);
                apps.push((Grid::new(views).with_grid_columns(columns).into(), rows_n));
            } else if views.len() == 1 {
                loops.extend(views);
            } else {
                loops.push(Vertical::new(views).with_row_shares(specs.iter().map(|v| v.share).collect::<Vec<_>>()).into());
            }
        }
        if !loops.is_empty() {
            rows.push(Grid::new(loops).into());
            shares.push(5.0);
        }
        for (app, n) in apps {
            rows.push(app);
            shares.push(2.0 * n.min(3) as f32);
        }
        if self.other_tags {
            rows.push(plot(TimeSeriesView::new("Other tags").with_origin(at(&paths::tags_root())), true));
            shares.push(if shares.is_empty() { 6.0 } else { 2.0 });
        }
        if self.period_events {
            rows.push(TextLogView::new("Events").with_origin(paths::periods()).into());
            shares.push(2.0);
        }
        let name = if overview {
            format!("Overview (min/max per {} samples)", self.frame_len.div_ceil(self.opts.overview_buckets.max(1)))
        } else {
            "Tags".to_string()
        };
        Vertical::new(rows).with_row_shares(shares).with_name(name).into()
    }

    /// The layout, and the blueprint path of each view [`RerunSink::send_blueprint`]
    /// completes, with what it adds.
    fn blueprint(&self) -> (Blueprint, Vec<(EntityPath, ViewExtra)>) {
        let mut plots = Vec::new();
        let mut replay = Vec::new();
        if self.overview {
            replay.push(self.tag_layout(&mut plots, true));
        }
        replay.push(self.tag_layout(&mut plots, false));
        let bp = Blueprint::new(self.with_diagnostics_tabs(replay, &mut plots))
            .with_time_panel(
                TimePanel::new().with_timeline(TIME_TIMELINE).with_play_state(PlayState::Paused).with_state(PanelState::Collapsed),
            )
            // Room for the plots; both panels open with one click.
            .with_blueprint_panel(BlueprintPanel::new().with_state(PanelState::Collapsed))
            .with_selection_panel(SelectionPanel::new().with_state(PanelState::Collapsed));
        (bp, plots)
    }

    /// The replay's tabs (Overview, when there is one, then Tags) and the
    /// diagnostics' tabs after them, or before them with
    /// [`RerunSink::focus_diagnostics`]; the first tab opens.
    pub(super) fn with_diagnostics_tabs(&self, mut replay: Vec<ContainerLike>, plots: &mut Vec<(EntityPath, ViewExtra)>) -> ContainerLike {
        let mut tabs: Vec<ContainerLike> = Vec::new();
        tabs.extend(self.oscillation_views(plots));
        tabs.extend(self.validation_views(plots));
        tabs.extend(self.audit_views(plots));
        if tabs.is_empty() && replay.len() == 1 {
            return replay.remove(0);
        }
        if self.diag_focus {
            tabs.extend(replay);
        } else {
            replay.extend(tabs);
            tabs = replay;
        }
        Tabs::new(tabs).into()
    }
}
