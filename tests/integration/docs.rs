//! The documentation stays true: README's generated tables follow the
//! goldens (`dynservo docs --check`), every image is in the figure
//! manifest, every relative link and named file resolves, and no
//! user-facing text mentions issue numbers.

use crate::common::{dynservo, tmpdir};
use clap::CommandFactory;
use dynservo::cli::docs;
use std::path::{Path, PathBuf};

fn root() -> &'static Path {
    Path::new(env!("CARGO_MANIFEST_DIR"))
}

fn read(p: &Path) -> String {
    std::fs::read_to_string(p).unwrap_or_else(|e| panic!("{}: {e}", p.display()))
}

/// README.md and docs/*.md, relative to the root.
fn markdown() -> Vec<PathBuf> {
    let mut v = docs::markdown_files(root()).unwrap();
    v.push(PathBuf::from("docs/figures/MANIFEST.md"));
    v
}

#[test]
fn docs_generated_tables_follow_the_goldens() {
    let stale = docs::check(root()).unwrap();
    let report: String = stale
        .iter()
        .map(|s| format!("--- {}\n{}", s.file, s.diff))
        .collect();
    assert!(
        stale.is_empty(),
        "stale generated blocks (run `cargo run -- docs --write`):\n{report}"
    );
}

/// A copy of what `dynservo docs` reads: README.md, docs/*.md, the goldens.
fn copy_tree(name: &str) -> PathBuf {
    let d = tmpdir(name);
    std::fs::create_dir_all(d.join("docs")).unwrap();
    std::fs::create_dir_all(d.join("tests/golden")).unwrap();
    for rel in docs::markdown_files(root()).unwrap() {
        std::fs::copy(root().join(&rel), d.join(&rel)).unwrap();
    }
    for e in std::fs::read_dir(root().join("tests/golden")).unwrap() {
        let p = e.unwrap().path();
        std::fs::copy(&p, d.join("tests/golden").join(p.file_name().unwrap())).unwrap();
    }
    d
}

#[test]
fn docs_check_fails_when_a_final_angle_changes_without_the_readme() {
    let d = copy_tree("docs-stale");
    assert_eq!(
        docs::check(&d).unwrap(),
        vec![],
        "the copy starts up to date"
    );

    // The run changes (its golden says 0.5° now), README does not follow.
    let g = d.join("tests/golden/robot-foe.json");
    let mut v: serde_json::Value = serde_json::from_str(&read(&g)).unwrap();
    assert!((v["final_angle_deg"].as_f64().unwrap() - 0.3994).abs() < 1e-3);
    v["final_angle_deg"] = serde_json::json!(0.5);
    std::fs::write(&g, serde_json::to_string_pretty(&v).unwrap()).unwrap();
    let stale = docs::check(&d).unwrap();
    assert_eq!(stale.len(), 1, "{stale:?}");
    assert_eq!(stale[0].file, "README.md");
    let minus =
        "-| `robot-foe` | AFMA6 | FOE (Eq. 8) | discrete | 27.99° | 0.40° | converged | 55 |";
    let plus =
        "+| `robot-foe` | AFMA6 | FOE (Eq. 8) | discrete | 27.99° | 0.50° | converged | 55 |";
    assert!(
        stale[0].diff.contains(minus) && stale[0].diff.contains(plus),
        "{}",
        stale[0].diff
    );
    // The command says so too (exit 1, the diff on stdout) …
    let out = dynservo(&["docs", "--check", "--root", d.to_str().unwrap()], &d);
    assert_eq!(out.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&out.stdout).contains(plus));
    // … and `--write` makes README follow.
    let out = dynservo(&["docs", "--write", "--root", d.to_str().unwrap()], &d);
    assert_eq!(out.status.code(), Some(0), "{out:?}");
    assert_eq!(docs::check(&d).unwrap(), vec![]);
    assert!(read(&d.join("README.md")).contains(&plus[1..]));

    // A hand edit of the table (the goldens unchanged) is stale as well.
    let readme = read(&d.join("README.md"));
    std::fs::write(
        d.join("README.md"),
        readme.replace("| 0.50° |", "| 0.45° |"),
    )
    .unwrap();
    let stale = docs::check(&d).unwrap();
    assert_eq!(stale.len(), 1);
    assert!(stale[0].diff.contains("0.45°") && stale[0].diff.contains("0.50°"));

    // A README without a block cannot pass by losing it.
    let cut = readme.replace("<!-- generated: robot-results", "<!-- robot-results");
    std::fs::write(d.join("README.md"), cut).unwrap();
    let e = docs::check(&d).unwrap_err();
    assert!(e.contains("robot-results"), "{e}");
}

/// Image paths of Markdown image links `![..](path)` in `text`.
fn images(text: &str) -> Vec<String> {
    links(text)
        .into_iter()
        .filter(|(img, _)| *img)
        .map(|(_, t)| t)
        .collect()
}

/// `(is_image, target)` of every inline Markdown link in `text`, code
/// blocks left out.
fn links(text: &str) -> Vec<(bool, String)> {
    let mut out = Vec::new();
    let mut in_code = false;
    for line in text.lines() {
        if line.trim_start().starts_with("```") {
            in_code = !in_code;
            continue;
        }
        if in_code {
            continue;
        }
        let b = line.as_bytes();
        let mut i = 0;
        while let Some(k) = line[i..].find("](") {
            let at = i + k;
            let start = at + 2;
            let Some(len) = line[start..].find(')') else {
                break;
            };
            let target = line[start..start + len]
                .split_whitespace()
                .next()
                .unwrap_or("");
            // `![alt](…)`: the `[` that opens this label follows a `!`.
            let open = line[..at].rfind('[');
            let img = open.is_some_and(|o| o > 0 && b[o - 1] == b'!');
            out.push((img, target.to_string()));
            i = start + len;
        }
    }
    out
}

/// GitHub's anchor of a heading: lower case, punctuation dropped, spaces
/// to `-`.
fn slug(heading: &str) -> String {
    heading
        .trim()
        .to_lowercase()
        .chars()
        .filter(|c| c.is_alphanumeric() || *c == ' ' || *c == '-' || *c == '_')
        .map(|c| if c == ' ' { '-' } else { c })
        .collect()
}

fn anchors(text: &str) -> Vec<String> {
    let mut in_code = false;
    let mut v = Vec::new();
    for line in text.lines() {
        if line.trim_start().starts_with("```") {
            in_code = !in_code;
        }
        if !in_code && line.starts_with('#') {
            v.push(slug(line.trim_start_matches('#')));
        }
    }
    v
}

#[test]
fn docs_figure_manifest_covers_every_image_and_every_shown_image_exists() {
    let manifest = read(&root().join("docs/figures/MANIFEST.md"));
    let listed: Vec<String> = manifest
        .lines()
        .filter_map(|l| l.strip_prefix("| `"))
        .filter_map(|l| l.split('`').next())
        .map(str::to_string)
        .collect();
    for dir in ["docs/figures", "docs/screenshots"] {
        for e in std::fs::read_dir(root().join(dir)).unwrap() {
            let name = e.unwrap().file_name().into_string().unwrap();
            if name.ends_with(".png") {
                let rel = format!("{dir}/{name}");
                assert!(
                    listed.contains(&rel),
                    "{rel} is not in docs/figures/MANIFEST.md"
                );
            }
        }
    }
    for row in manifest.lines().filter(|l| l.starts_with("| `")) {
        let cells: Vec<&str> = row.split(" | ").collect();
        assert_eq!(cells.len(), 4, "{row}");
        let added = cells[2];
        let ok = added.len() == 18
            && added[..7].bytes().all(|c| c.is_ascii_hexdigit())
            && added.as_bytes()[7] == b' '
            && added.as_bytes()[12] == b'-';
        assert!(ok, "`{added}`: not `COMMIT YYYY-MM-DD` in {row}");
        assert!(!cells[1].trim().is_empty(), "no command in {row}");
    }
    for f in &listed {
        assert!(root().join(f).is_file(), "{f} is listed but missing");
    }
    for rel in markdown() {
        let text = read(&root().join(&rel));
        for img in images(&text) {
            if img.starts_with("http") {
                continue;
            }
            let p = root().join(&rel).parent().unwrap().join(&img);
            assert!(p.is_file(), "{}: image {img} does not exist", rel.display());
            let canon = p.canonicalize().unwrap();
            let from_root = canon.strip_prefix(root().canonicalize().unwrap()).unwrap();
            let from_root = from_root.to_str().unwrap().replace('\\', "/");
            assert!(
                listed.contains(&from_root),
                "{}: image {from_root} is not in the manifest",
                rel.display()
            );
        }
    }
}

/// Words in `text` that look like repository paths (`docs/X.md`,
/// `src/filter`, `assets/robots/`), backticked or bare.
fn named_paths(text: &str) -> Vec<String> {
    const TOP: &[&str] = &[
        "docs/",
        "src/",
        "tests/",
        "scenarios/",
        "assets/",
        "benches/",
        "fuzz/",
    ];
    let mut out = Vec::new();
    for word in text.split(|c: char| c.is_whitespace() || "`()[]<>\"',;*".contains(c)) {
        let w = word.trim_end_matches(['.', ':', '!', '?']);
        if TOP.iter().any(|t| w.starts_with(t))
            && !w.contains(['*', '{', '$', '<', '…', '#'])
            && !w.contains("NAME")
        {
            out.push(w.to_string());
        }
    }
    out
}

#[test]
fn docs_every_relative_link_and_named_path_resolves() {
    let mut bad = Vec::new();
    for rel in markdown() {
        let text = read(&root().join(&rel));
        let dir = root().join(&rel).parent().unwrap().to_path_buf();
        for (_, target) in links(&text) {
            if target.starts_with("http") || target.starts_with("mailto:") {
                continue;
            }
            let (file, anchor) = target.split_once('#').unwrap_or((&target, ""));
            let path = if file.is_empty() {
                root().join(&rel)
            } else {
                dir.join(file)
            };
            if !path.exists() {
                bad.push(format!("{}: link {target}", rel.display()));
                continue;
            }
            if !anchor.is_empty()
                && path.extension().is_some_and(|e| e == "md")
                && !anchors(&read(&path)).iter().any(|a| a == anchor)
            {
                bad.push(format!("{}: anchor {target}", rel.display()));
            }
        }
        for p in named_paths(&text) {
            // Named from the root (README's convention) or from the file's
            // directory; files the reader is told to write (`src/control/
            // mylaw.rs`) and the fuzzers' working corpus (not committed) are
            // not expected to exist.
            let not_committed = p.contains("/my") || p == "fuzz/corpus";
            if !not_committed && !root().join(&p).exists() && !dir.join(&p).exists() {
                bad.push(format!("{}: path {p}", rel.display()));
            }
        }
    }
    // The comments of the cluster recipes and study files.
    for e in std::fs::read_dir(root().join("docs/studies")).unwrap() {
        let f = e.unwrap().path();
        let text = read(&f);
        let comments: String = text
            .lines()
            .filter_map(|l| l.trim_start().strip_prefix('#'))
            .map(|l| format!("{l}\n"))
            .collect();
        let mut named = named_paths(&comments);
        for w in comments.split(|c: char| c.is_whitespace() || "`()\"',;".contains(c)) {
            let w = w.trim_end_matches(['.', ':']);
            let known = [".md", ".toml", ".sh", ".sbatch", ".yaml"];
            if !w.contains('/') && known.iter().any(|k| w.ends_with(k)) && w.len() > 4 {
                named.push(w.to_string());
            }
        }
        for p in named {
            let ok = [root(), root().join("docs").as_path(), f.parent().unwrap()]
                .iter()
                .any(|d| d.join(&p).exists());
            // Placeholders of the usage lines (`my-study.toml`, `study.toml`).
            let placeholder = p.contains("study.toml") || p.contains("SWEEP");
            if !ok && !placeholder {
                bad.push(format!("{}: path {p}", f.display()));
            }
        }
    }
    assert!(
        bad.is_empty(),
        "dangling links and paths:\n{}",
        bad.join("\n")
    );
}

/// Where `text` says `issue N` (any case, any spacing).
fn issue_numbers(text: &str) -> Vec<String> {
    let lower = text.to_lowercase();
    let mut hits = Vec::new();
    let mut from = 0;
    while let Some(i) = lower[from..].find("issue") {
        let at = from + i;
        let rest = lower[at + 5..].trim_start_matches([' ', '#', '\t']);
        if rest.starts_with(|c: char| c.is_ascii_digit()) {
            let line = lower[..at].matches('\n').count() + 1;
            let excerpt: String = lower[at..].chars().take(40).collect();
            hits.push(format!("line {line}: {excerpt}"));
        }
        from = at + 5;
    }
    hits
}

#[test]
fn docs_user_facing_text_has_no_issue_numbers() {
    let mut texts: Vec<(String, String)> = Vec::new();
    // Every subcommand's help, as `--help` prints it.
    fn walk(cmd: &mut clap::Command, path: String, out: &mut Vec<(String, String)>) {
        out.push((format!("{path} --help"), cmd.render_long_help().to_string()));
        for sub in cmd.get_subcommands_mut() {
            let p = format!("{path} {}", sub.get_name());
            walk(sub, p, out);
        }
    }
    let mut cli = dynservo::cli::Cli::command();
    cli.build();
    walk(&mut cli, "dynservo".into(), &mut texts);
    assert!(texts.len() > 10, "{} help texts", texts.len());
    let out = dynservo(&["list"], root());
    texts.push((
        "dynservo list".into(),
        String::from_utf8_lossy(&out.stdout).into(),
    ));
    let out = dynservo(&["sweep", "--list"], root());
    texts.push((
        "dynservo sweep --list".into(),
        String::from_utf8_lossy(&out.stdout).into(),
    ));
    for rel in markdown() {
        texts.push((rel.display().to_string(), read(&root().join(&rel))));
    }
    for dir in ["scenarios", "scenarios/sweeps", "docs/studies"] {
        for e in std::fs::read_dir(root().join(dir)).unwrap() {
            let p = e.unwrap().path();
            if p.is_file() {
                texts.push((p.display().to_string(), read(&p)));
            }
        }
    }
    let hits: Vec<String> = texts
        .iter()
        .flat_map(|(name, t)| {
            issue_numbers(t)
                .into_iter()
                .map(move |h| format!("{name}: {h}"))
        })
        .collect();
    assert!(
        hits.is_empty(),
        "issue numbers in user-facing text:\n{}",
        hits.join("\n")
    );
    assert_eq!(issue_numbers("see Issue 13, part 2").len(), 1);
}
