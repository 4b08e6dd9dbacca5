//! `dynservo docs`: the tables of README.md (and docs/*.md) that are
//! generated from the built-ins, and the check that they are up to date.
//!
//! A generated block sits between two marker comments:
//!
//! ```text
//! <!-- generated: robot-results (dynservo docs --write) -->
//! …
//! <!-- end generated -->
//! ```
//!
//! The blocks are made from the built-in scenarios and sweeps embedded in
//! the binary (names, descriptions, laws, arms) and from the committed
//! golden runs, `tests/golden/NAME.json` (final angle, status, iterations)
//! and the first row of `tests/golden/NAME.csv` (start angle). The golden
//! test checks that every built-in's run equals its golden, so the tables
//! follow the runs without running them again. Measured results of the
//! built-in sweeps have no machine-readable source in the tree: they stay
//! in docs/STUDIES.md, outside the generated block.

use crate::run::RunError;
use crate::scenario::{self, builtin, InputError, WorldKind};
use crate::study;
use std::path::{Path, PathBuf};

/// The opening marker's prefix: `<!-- generated: NAME` then anything up to `-->`.
pub const OPEN: &str = "<!-- generated: ";
/// The closing marker.
pub const CLOSE: &str = "<!-- end generated -->";

/// The generated blocks, by name: what each one holds.
pub const BLOCKS: &[(&str, &str)] = &[
    (
        "robot-results",
        "final angle of every robot-world built-in (tests/golden)",
    ),
    (
        "kinematic-results",
        "final angle of every kinematic built-in (tests/golden)",
    ),
    (
        "builtin-scenarios",
        "every built-in scenario with the first line of its description",
    ),
    (
        "builtin-sweeps",
        "every built-in sweep: base scenario, cases, description",
    ),
];

/// Blocks README.md must hold (the check fails if one is missing, so that
/// deleting a marker cannot make a stale table pass).
pub const README_BLOCKS: &[&str] = &[
    "robot-results",
    "kinematic-results",
    "builtin-scenarios",
    "builtin-sweeps",
];

/// One Markdown file whose generated blocks differ from what the built-ins give.
#[derive(Debug, Clone, PartialEq)]
pub struct Stale {
    /// The file, relative to the repository root.
    pub file: String,
    /// The text the file should have.
    pub expected: String,
    /// A line diff of the stale blocks (`-` in the file, `+` generated).
    pub diff: String,
}

/// The Markdown files that may hold generated blocks: README.md and
/// docs/*.md under `root`, sorted.
pub fn markdown_files(root: &Path) -> Result<Vec<PathBuf>, String> {
    let mut files = vec![PathBuf::from("README.md")];
    let docs = root.join("docs");
    let mut more: Vec<PathBuf> = std::fs::read_dir(&docs)
        .map_err(|e| format!("{}: {e}", docs.display()))?
        .filter_map(|e| e.ok())
        .map(|e| e.path())
        .filter(|p| p.extension().is_some_and(|x| x == "md"))
        .filter_map(|p| p.strip_prefix(root).ok().map(Path::to_path_buf))
        .collect();
    more.sort();
    files.extend(more);
    Ok(files)
}

/// The text of one generated block (without its markers), from the
/// built-ins and the goldens under `root/tests/golden`.
pub fn block(name: &str, root: &Path) -> Result<String, String> {
    match name {
        "robot-results" => results_table(root, WorldKind::Robot),
        "kinematic-results" => results_table(root, WorldKind::Kinematic),
        "builtin-scenarios" => scenario_table(),
        "builtin-sweeps" => sweep_table(),
        _ => Err(format!(
            "unknown generated block `{name}` (known: {})",
            BLOCKS.iter().map(|b| b.0).collect::<Vec<_>>().join(", ")
        )),
    }
}

/// `text` with every generated block replaced by what [`block`] gives, or
/// an error naming the line of a malformed marker. A marker whose name is
/// not one of [`BLOCKS`] belongs to someone else and is left as it is.
pub fn regenerate(text: &str, root: &Path) -> Result<String, String> {
    Ok(split(text)?
        .into_iter()
        .map(|part| match part {
            Part::Text(t) => Ok(t.to_string()),
            Part::Block { open, name, .. } => {
                Ok(format!("{open}\n{}{CLOSE}\n", block(name, root)?))
            }
        })
        .collect::<Result<Vec<_>, String>>()?
        .concat())
}

/// Names of the generated blocks in `text`, in order.
pub fn block_names(text: &str) -> Result<Vec<String>, String> {
    Ok(split(text)?
        .into_iter()
        .filter_map(|p| match p {
            Part::Block { name, .. } => Some(name.to_string()),
            Part::Text(_) => None,
        })
        .collect())
}

/// Every Markdown file under `root` whose generated blocks are stale; an
/// error when a marker is malformed or README.md lacks
/// one of [`README_BLOCKS`].
pub fn check(root: &Path) -> Result<Vec<Stale>, String> {
    let mut stale = Vec::new();
    for rel in markdown_files(root)? {
        let path = root.join(&rel);
        let text =
            std::fs::read_to_string(&path).map_err(|e| format!("{}: {e}", path.display()))?;
        let file = rel.display().to_string();
        if file == "README.md" {
            let names = block_names(&text).map_err(|e| format!("{file}: {e}"))?;
            for want in README_BLOCKS {
                if !names.iter().any(|n| n == want) {
                    return Err(format!(
                        "{file}: no generated block `{want}` (`{OPEN}{want} -->` … `{CLOSE}`)"
                    ));
                }
            }
        }
        let expected = regenerate(&text, root).map_err(|e| format!("{file}: {e}"))?;
        if expected != text {
            stale.push(Stale {
                diff: diff(&text, &expected),
                file,
                expected,
            });
        }
    }
    Ok(stale)
}

/// Rewrites the stale generated blocks under `root`; returns the files written.
pub fn write(root: &Path) -> Result<Vec<String>, String> {
    let stale = check(root)?;
    for s in &stale {
        let p = root.join(&s.file);
        std::fs::write(&p, &s.expected).map_err(|e| format!("{}: {e}", p.display()))?;
    }
    Ok(stale.into_iter().map(|s| s.file).collect())
}

/// `dynservo docs --check | --write` in the current directory (the
/// repository root): exit status 1 with a diff when a block is stale.
pub fn docs(check_only: bool, root: &Path) -> Result<(), RunError> {
    let input = |m: String| RunError::Input(InputError::plain("dynservo docs", m));
    if check_only {
        let stale = check(root).map_err(input)?;
        if stale.is_empty() {
            println!("docs: every generated block is up to date");
            return Ok(());
        }
        for s in &stale {
            println!(
                "--- {} (stale; `dynservo docs --write` rewrites it)",
                s.file
            );
            print!("{}", s.diff);
        }
        return Err(RunError::Failed(format!(
            "{} file(s) with stale generated blocks",
            stale.len()
        )));
    }
    let written = write(root).map_err(input)?;
    if written.is_empty() {
        println!("docs: every generated block is up to date");
    }
    for f in written {
        println!("docs: rewrote {f}");
    }
    Ok(())
}

enum Part<'a> {
    Text(&'a str),
    Block { open: &'a str, name: &'a str },
}

/// Splits `text` into plain text and generated blocks (marker line kept).
fn split(text: &str) -> Result<Vec<Part<'_>>, String> {
    let mut parts = Vec::new();
    let mut rest = text;
    let mut line = 1;
    let mut search_from = 0;
    while let Some(i) = find_marker(&rest[search_from..], OPEN) {
        let at = search_from + i;
        let after = &rest[at..];
        // Another tool's (or a hand-kept) block: `<!-- generated: NAME …`
        // with a NAME that is not ours stays plain text.
        let first = after[OPEN.len()..].split_whitespace().next().unwrap_or("");
        if !BLOCKS.iter().any(|b| b.0 == first) {
            search_from = at + OPEN.len();
            continue;
        }
        parts.push(Part::Text(&rest[..at]));
        line += rest[..at].matches('\n').count();
        let eol = after
            .find('\n')
            .ok_or(format!("line {line}: marker at end of file"))?;
        let open = &after[..eol];
        if !open.trim_end().ends_with("-->") {
            return Err(format!(
                "line {line}: marker `{open}` does not end with `-->`"
            ));
        }
        let name = open[OPEN.len()..]
            .trim_end_matches("-->")
            .split_whitespace()
            .next()
            .ok_or(format!("line {line}: marker without a name"))?;
        let body = &after[eol + 1..];
        let end = find_marker(body, CLOSE)
            .ok_or(format!("line {line}: block `{name}` without `{CLOSE}`"))?;
        if find_marker(&body[..end], OPEN).is_some() {
            return Err(format!("line {line}: block `{name}` holds another marker"));
        }
        let close_eol = body[end..].find('\n').map_or(body.len(), |i| end + i + 1);
        parts.push(Part::Block { open, name });
        line += 1 + body[..close_eol].matches('\n').count();
        rest = &body[close_eol..];
        search_from = 0;
    }
    parts.push(Part::Text(rest));
    Ok(parts)
}

/// Byte offset of `marker` at the start of a line of `text`.
fn find_marker(text: &str, marker: &str) -> Option<usize> {
    let mut from = 0;
    while let Some(i) = text[from..].find(marker) {
        let at = from + i;
        if at == 0 || text.as_bytes()[at - 1] == b'\n' {
            return Some(at);
        }
        from = at + marker.len();
    }
    None
}

/// A line diff (longest common subsequence) of `old` against `new`: the
/// lines that differ, `-` old and `+` new, each hunk after its line number.
pub fn diff(old: &str, new: &str) -> String {
    let a: Vec<&str> = old.lines().collect();
    let b: Vec<&str> = new.lines().collect();
    let (n, m) = (a.len(), b.len());
    let mut l = vec![vec![0u32; m + 1]; n + 1];
    for i in (0..n).rev() {
        for j in (0..m).rev() {
            l[i][j] = if a[i] == b[j] {
                l[i + 1][j + 1] + 1
            } else {
                l[i + 1][j].max(l[i][j + 1])
            };
        }
    }
    let (mut i, mut j) = (0, 0);
    let mut out = String::new();
    let mut in_hunk = false;
    while i < n || j < m {
        if i < n && j < m && a[i] == b[j] {
            i += 1;
            j += 1;
            in_hunk = false;
            continue;
        }
        if !in_hunk {
            out += &format!("@@ line {}\n", i + 1);
            in_hunk = true;
        }
        if j < m && (i == n || l[i][j + 1] >= l[i + 1][j]) {
            out += &format!("+{}\n", b[j]);
            j += 1;
        } else {
            out += &format!("-{}\n", a[i]);
            i += 1;
        }
    }
    out
}

/// A built-in's golden JSON summary.
fn golden(root: &Path, name: &str) -> Result<serde_json::Value, String> {
    let p = root.join("tests/golden").join(format!("{name}.json"));
    let text = std::fs::read_to_string(&p).map_err(|e| format!("{}: {e}", p.display()))?;
    serde_json::from_str(&text).map_err(|e| format!("{}: {e}", p.display()))
}

/// The angle of a built-in's golden CSV's first row (the start).
fn start_angle(root: &Path, name: &str) -> Result<f64, String> {
    let p = root.join("tests/golden").join(format!("{name}.csv"));
    let text = std::fs::read_to_string(&p).map_err(|e| format!("{}: {e}", p.display()))?;
    let mut lines = text.lines();
    let header = lines.next().unwrap_or("");
    let col = header
        .split(',')
        .position(|c| c == "angle_deg")
        .ok_or(format!("{}: no angle_deg column", p.display()))?;
    lines
        .next()
        .and_then(|row| row.split(',').nth(col))
        .and_then(|v| v.parse().ok())
        .ok_or(format!("{}: no first row with an angle", p.display()))
}

/// An angle in degrees as the tables print it: two decimals from 1°, two
/// significant digits down to 0.001°, scientific below.
pub fn angle(deg: f64) -> String {
    let a = deg.abs();
    if a == 0.0 {
        "0°".to_string()
    } else if a >= 1.0 {
        format!("{deg:.2}°")
    } else if a >= 1e-3 {
        let decimals = (1 - a.log10().floor() as i32).max(0) as usize;
        format!("{deg:.decimals$}°")
    } else {
        format!("{deg:.1e}°")
    }
}

/// The law's name as the report numbers it.
fn law_label(law: &str) -> String {
    match law {
        "foe" => "FOE (Eq. 8)".into(),
        "accel" => "Eq. 18".into(),
        "vel20" => "Eq. 20".into(),
        "vel22" => "Eq. 22".into(),
        other => other.into(),
    }
}

/// The arm of a robot scenario: the built-in's short name or the URDF path.
fn arm_label(urdf: &str) -> String {
    match urdf.strip_prefix("builtin:") {
        Some("afma6") => "AFMA6".into(),
        Some("panda") => "Panda".into(),
        Some("iiwa") => "iiwa".into(),
        Some(other) => other.into(),
        None => format!("`{urdf}`"),
    }
}

/// A Markdown table cell: `|` escaped, one line.
fn cell(s: &str) -> String {
    s.replace('|', "\\|").replace('\n', " ")
}

fn field<'a>(
    v: &'a serde_json::Value,
    key: &str,
    name: &str,
) -> Result<&'a serde_json::Value, String> {
    v.get(key)
        .ok_or(format!("tests/golden/{name}.json: no `{key}`"))
}

fn results_table(root: &Path, world: WorldKind) -> Result<String, String> {
    let robot = world == WorldKind::Robot;
    let mut out = if robot {
        String::from(
            "| scenario | arm | law | control | start | final angle | status | iterations |\n\
             |---|---|---|---|---:|---:|---|---:|\n",
        )
    } else {
        String::from(
            "| scenario | law | control | start | final angle | status | iterations |\n\
             |---|---|---|---:|---:|---|---:|\n",
        )
    };
    for (name, text) in builtin::BUILTIN {
        let s = scenario::parse(text, name).map_err(|e| e.to_string())?;
        if s.scenario.world != world {
            continue;
        }
        let g = golden(root, name)?;
        let str_of = |k: &str| -> Result<String, String> {
            Ok(field(&g, k, name)?.as_str().unwrap_or_default().to_string())
        };
        let final_deg = field(&g, "final_angle_deg", name)?.as_f64().ok_or(format!(
            "tests/golden/{name}.json: final_angle_deg is not a number"
        ))?;
        let iterations = field(&g, "iterations", name)?;
        let arm = if robot {
            format!(" {} |", arm_label(&s.robot.urdf))
        } else {
            String::new()
        };
        out += &format!(
            "| `{name}` |{arm} {} | {} | {} | {} | {} | {iterations} |\n",
            law_label(&str_of("law")?),
            str_of("mode")?,
            angle(start_angle(root, name)?),
            angle(final_deg),
            str_of("status")?,
        );
    }
    Ok(out)
}

fn scenario_table() -> Result<String, String> {
    let mut out = String::from("| name | world | what |\n|---|---|---|\n");
    for (name, text) in builtin::BUILTIN {
        let s = scenario::parse(text, name).map_err(|e| e.to_string())?;
        let world = match s.scenario.world {
            WorldKind::Kinematic => "kinematic",
            WorldKind::Robot => "robot",
        };
        out += &format!("| `{name}` | {world} | {} |\n", cell(s.scenario.summary()));
    }
    Ok(out)
}

fn sweep_table() -> Result<String, String> {
    let mut out = String::from("| sweep | base scenario | cases | what |\n|---|---|---:|---|\n");
    for (name, _) in study::builtin::BUILTIN {
        let loaded = study::load_sweep(name).map_err(|e| e.to_string())?;
        let meta = loaded.file.sweep.clone();
        let plan = study::Plan::new(loaded).map_err(|e| e.to_string())?;
        out += &format!(
            "| `{name}` | `{}` | {} | {} |\n",
            meta.base,
            plan.len(),
            cell(&meta.description)
        );
    }
    Ok(out)
}
