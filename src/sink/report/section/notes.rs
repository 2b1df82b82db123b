//! How the report was made and how to read it.

use super::Builder;
use crate::sink::report::ReportMeta;
use crate::sink::report::doc::{Block, Section, Table, b, code, t};
use crate::sink::report::fmt::{self, NULL};

impl Builder<'_> {
    pub(super) fn notes(&mut self, meta: &ReportMeta) -> Section {
        let r = self.report;
        let mut blocks = Vec::new();
        if !r.skipped.is_empty() {
            blocks.push(Block::Heading("Not computed".into()));
            blocks.push(Block::List(r.skipped.iter().map(|s| vec![b(s.what.clone()), t(format!(": {}", s.reason))]).collect()));
        }
        if !r.windows.is_empty() {
            blocks.push(Block::Heading("Windows".into()));
            let mut tab = Table::new("Calendar windows of the trends", &["Window", "From", "To", "Samples#"]);
            for w in &r.windows {
                tab.row(vec![
                    vec![b(w.label.clone())],
                    vec![t(fmt::time(self.t_ns(w.start_sample)))],
                    vec![t(fmt::time(self.t_ns(w.end_sample)))],
                    vec![t(fmt::int(w.end_sample.saturating_sub(w.start_sample)))],
                ]);
            }
            blocks.push(Block::Table(tab));
        }
        blocks.push(Block::Heading("About this report".into()));
        blocks.push(Block::Para(vec![
            t(format!("Written by forensics {} from ", meta.forensics_version)),
            code(meta.command.clone()),
            t(format!(
                ". It implements the MPC audit of H. Jiang's thesis (2008), ch. 7. Times are UTC. Percentages of time are of \
                 MPC-on time unless said otherwise; \"{NULL}\" marks a value that could not be computed (no MPC-off data, no \
                 limit, no model). The numbers are those of the JSON report and findings.parquet; this page only draws them."
            )),
        ]));
        Section { id: "notes".into(), title: "Notes".into(), blocks }
    }
}
