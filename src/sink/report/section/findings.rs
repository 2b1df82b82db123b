//! Every finding of the audit, most severe first.

use super::{Builder, sev_name, sev_tone};
use crate::sink::report::doc::{Block, Section, Table, b, badge, t};
use crate::sink::report::fmt::NULL;

impl Builder<'_> {
    pub(super) fn findings(&mut self) -> Section {
        let r = self.report;
        let mut head = vec!["Severity", "Topic"];
        if self.multi {
            head.push("App");
        }
        head.extend(["Subject", "Finding"]);
        let mut tab = Table::new("All findings, most severe first", &head);
        for f in &r.findings {
            let mut row = vec![vec![badge(sev_tone(f.severity), sev_name(f.severity))], vec![t(f.topic.clone())]];
            if self.multi {
                row.push(vec![t(f.app.clone().unwrap_or_else(|| NULL.into()))]);
            }
            row.extend([vec![b(f.subject.clone())], vec![t(f.text.clone())]]);
            tab.row(row);
        }
        let blocks =
            if r.findings.is_empty() { vec![Block::Para(vec![t("The audit found nothing to report.")])] } else { vec![Block::Table(tab)] };
        Section { id: "findings".into(), title: "All findings".into(), blocks }
    }
}
