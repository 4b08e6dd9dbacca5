//! Criterion benchmarks: the same cases as `dynservo bench`
//! (`dynservo::bench::cases`), each timed by criterion.

use criterion::{criterion_group, criterion_main, Criterion};

fn all(c: &mut Criterion) {
    let cases = dynservo::bench::cases().unwrap_or_else(|e| panic!("bench setup: {e}"));
    for mut case in cases {
        let id = case.id();
        let mut g = c.benchmark_group(case.group);
        if case.group == "scenario" || case.group == "sweep" {
            g.sample_size(10);
        }
        g.bench_function(id.trim_start_matches(&format!("{}/", case.group)), |b| {
            b.iter(|| (case.run)().unwrap_or_else(|e| panic!("{e}")))
        });
        g.finish();
    }
}

criterion_group!(benches, all);
criterion_main!(benches);
