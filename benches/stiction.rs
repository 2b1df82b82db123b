//! The whole stiction assessment of one loop (every method, the Hammerstein
//! grid included) on 10 000 samples, the size of issue's speed goal
//! (under 50 ms in release): a sticky and a free flow loop, and a sticky
//! integrating level loop, from the simulated benchmark's generator.
//!
//! ```sh
//! cargo bench --bench stiction -- --warm-up-time 1 --measurement-time 5
//! ```

use std::hint::black_box;

use criterion::{Criterion, criterion_group, criterion_main};
use forensics::diag::stiction::{StictionOptions, assess};
use forensics::plant::LoopKind;
use forensics::sim::stiction_bench::{Case, Valve, simulate};

/// The binary's allocator (src/main.rs).
#[global_allocator]
static GLOBAL: mimalloc::MiMalloc = mimalloc::MiMalloc;

fn cases() -> Vec<(&'static str, Case)> {
    let sticky = Case { samples: 10_000, ..Case::example_sticky_flow(7) };
    let free = Case { sticky: false, valve: Valve::Linear, ..sticky.clone() };
    let level = Case { kind: LoopKind::Level, integrating: true, gain: 0.05, tau1: 0.0, ti_min: 20.0, ..sticky.clone() };
    vec![("sticky flow", sticky), ("free flow", free), ("sticky level (integrating)", level)]
}

fn bench(c: &mut Criterion) {
    let mut g = c.benchmark_group("stiction assessment, 10 000 samples");
    g.sample_size(20);
    let o = StictionOptions::default();
    for (name, case) in cases() {
        let rec = simulate(&case);
        let input = rec.input();
        let a = assess(&input, &o);
        eprintln!("{name}: {:?} (P = {:.2}): {}", a.verdict, a.probability, a.reasoning.join(" "));
        for m in &a.methods {
            eprintln!("  {}: {}", m.method.label(), m.reason);
        }
        g.bench_function(name, |b| b.iter(|| black_box(assess(&input, &o))));
    }
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
