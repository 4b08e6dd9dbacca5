//! Benchmark cases shared by `cargo bench` (criterion) and `dynservo bench`.
//!
//! Each [`Case`] owns its inputs and buffers and runs one unit of work per
//! call (one frame pair, one rendered frame, one loop iteration, one whole
//! scenario), calling the same library code as the runs and the tests.

pub(crate) mod cases;

pub use cases::cases;

use std::time::Instant;

/// One benchmark: a name, an image size and the work to time.
pub struct Case {
    /// Group, e.g. `motion`, `render`, `robot`, `kinematic`.
    pub group: &'static str,
    /// What is timed.
    pub name: String,
    /// Image size, when the work is on images.
    pub size: Option<(usize, usize)>,
    /// The target from the issues, ms (for the table).
    pub target_ms: Option<f64>,
    /// One unit of work; an error stops the bench (a failing stage must not
    /// look fast).
    pub run: Box<dyn FnMut() -> Result<(), String>>,
}

impl Case {
    /// Full criterion id: `group/name/WxH`.
    pub fn id(&self) -> String {
        match self.size {
            Some((w, h)) => format!("{}/{}/{w}x{h}", self.group, self.name),
            None => format!("{}/{}", self.group, self.name),
        }
    }
}

/// Median and minimum wall time of `reps` calls after `warmup` calls, ms;
/// the first failing call's error, naming the case.
pub fn time_case(case: &mut Case, warmup: usize, reps: usize) -> Result<(f64, f64), String> {
    let id = case.id();
    let fail = |e: String| format!("{id}: {e}");
    for _ in 0..warmup {
        (case.run)().map_err(fail)?;
    }
    let mut t = Vec::with_capacity(reps.max(1));
    for _ in 0..reps.max(1) {
        let s = Instant::now();
        (case.run)().map_err(fail)?;
        t.push(s.elapsed().as_secs_f64() * 1e3);
    }
    t.sort_by(f64::total_cmp);
    Ok((t[t.len() / 2], t[0]))
}

/// Median and minimum of a list of times, ms.
fn median_min(mut t: Vec<f64>) -> (f64, f64) {
    t.sort_by(f64::total_cmp);
    (t[t.len() / 2], t[0])
}

/// Prints the table of `dynservo bench`; stops at the first case that fails.
///
/// The sweep rows (1 and 2 jobs) are timed interleaved, one call of each in
/// turn, so that a change of the machine's speed during the bench (a VM's
/// neighbours) weighs on both and not on their ratio.
pub fn print_table(quick: bool) -> Result<(), String> {
    let (warmup, reps) = if quick { (2, 10) } else { (10, 100) };
    println!("| group | case | image | median ms | min ms | target ms |");
    println!("|---|---|---|---:|---:|---:|");
    let row = |c: &Case, m: f64, lo: f64| {
        let size = c.size.map_or("-".to_string(), |(w, h)| format!("{w}×{h}"));
        let target = c.target_ms.map_or("-".to_string(), |t| format!("≤ {t}"));
        println!(
            "| {} | {} | {size} | {m:.3} | {lo:.3} | {target} |",
            c.group, c.name
        );
    };
    let (mut sweeps, others): (Vec<Case>, Vec<Case>) =
        cases()?.into_iter().partition(|c| c.group == "sweep");
    for mut c in others {
        let (m, lo) = if c.group == "scenario" {
            time_case(&mut c, 1, if quick { 2 } else { 5 })?
        } else {
            time_case(&mut c, warmup, reps)?
        };
        row(&c, m, lo);
    }
    let sweep_reps = if quick { 3 } else { 7 };
    let mut times = vec![Vec::with_capacity(sweep_reps); sweeps.len()];
    for rep in 0..=sweep_reps {
        for (c, t) in sweeps.iter_mut().zip(&mut times) {
            let s = Instant::now();
            (c.run)().map_err(|e| format!("{}: {e}", c.id()))?;
            // The first round warms up.
            if rep > 0 {
                t.push(s.elapsed().as_secs_f64() * 1e3);
            }
        }
    }
    let mut sweep_ms = Vec::new();
    for (c, t) in sweeps.iter().zip(times) {
        let (m, lo) = median_min(t);
        row(c, m, lo);
        sweep_ms.push(m);
    }
    #[cfg(feature = "study")]
    if let [one, two] = sweep_ms[..] {
        let runs = cases::SWEEP_RUNS as f64;
        println!();
        println!(
            "sweep: {:.1} runs/s with 1 job, {:.1} runs/s with 2 jobs (target ≥ 20), speed-up {:.2}× (target ≥ 1.8); peak RSS of this process {} MB",
            runs / one * 1e3,
            runs / two * 1e3,
            one / two,
            crate::study::runner::peak_rss_mb().map_or("-".into(), |m| format!("{m:.0}"))
        );
    }
    Ok(())
}
