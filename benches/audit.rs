//! The MPC health audit (ch. 7) of the audit benchmark plant: 8 CVs × 4 MVs
//! × 5 FFs over 13 weeks at 1 minute (131 040 samples), simulated from
//! `benches/data/audit-13w.scenario.toml` once, in memory. Measured: the
//! whole `diag::mpc::analyse` (13 weekly windows plus the whole log, every
//! statistic, fits for k = 1 … 15) without and with re-identification (last
//! week, 8 MISO ARX fits with 9 inputs' reductions).
//!
//! `cargo bench --bench audit`; end to end with peak memory:
//! `scripts/bench-audit.sh`. Figures in docs/benchmarks.md.

use std::hint::black_box;
use std::path::PathBuf;

use criterion::{Criterion, criterion_group, criterion_main};
use forensics::diag::mpc::{AuditOptions, analyse};
use forensics::frame::{AlignOptions, TagFrame};
use forensics::plant::Plant;
use forensics::sim::{Scenario, run};

fn bench(c: &mut Criterion) {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("benches/data/audit-13w.scenario.toml");
    let out = run(&Scenario::load(&path).expect("scenario")).expect("simulates");
    let frame = TagFrame::align(&out.log, &AlignOptions::default()).expect("aligns");
    let plant = Plant::from_file(out.plant).expect("valid plant");
    assert_eq!(frame.len, 131_040);
    let mut g = c.benchmark_group("audit_13w_8cv_4mv_5ff");
    g.sample_size(10);
    let mut o = AuditOptions::default();
    o.reidentify = false;
    g.bench_function("statistics_and_fits", |b| b.iter(|| black_box(analyse(&frame, &plant, &o).expect("audit"))));
    let o = AuditOptions::default();
    g.bench_function("with_reidentification", |b| b.iter(|| black_box(analyse(&frame, &plant, &o).expect("audit"))));
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
