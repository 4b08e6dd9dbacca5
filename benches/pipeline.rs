//! Criterion benchmarks: the same cases as `dynservo bench`
//! (`dynservo::bench::cases`), each timed by criterion.

use criterion::{criterion_group, criterion_main, Criterion};

fn all(c: &mut Criterion) {
    for mut case in dynservo::bench::cases() {
        let id = case.id();
        let mut g = c.benchmark_group(case.group);
        if case.group == "scenario" {
            g.sample_size(10);
        }
        g.bench_function(id.trim_start_matches(&format!("{}/", case.group)), |b| {
            b.iter(|| (case.run)())
        });
        g.finish();
    }
}

criterion_group!(benches, all);
criterion_main!(benches);
