//! Studies: `dynservo sweep` runs many variants of a scenario.
//!
//! A sweep file ([`file`]) names a base scenario, grid axes and random axes
//! over any scenario field by its dotted path, repeats and one seed. The
//! [`plan`] expands it into cases, a pure function of the file. The
//! [`runner`] runs a shard of them on worker threads ([`exec`]: one case,
//! a robot experiment reused between cases), journals each [`row`] as it
//! finishes and merges them into Parquet ([`parquet`], [`store`]). A whole
//! sweep also gets [`outputs`]: `summary.json`, `report.png` ([`figure`])
//! and `comparison.rrd` ([`compare`]). `docs/STUDIES.md` is the user guide.

pub mod builtin;
pub mod compare;
pub mod exec;
pub mod figure;
pub mod file;
pub mod outputs;
pub mod parquet;
pub mod plan;
pub mod row;
pub mod runner;
pub mod store;
pub mod value;

pub use file::{load_sweep, LoadedSweep, SweepFile};
pub use plan::{CaseSpec, Plan};
pub use row::{ResultsMeta, Row};
pub use runner::{run_sweep, SweepOptions, SweepOutcome};
