//! `dynservo photos`: exports the real-photograph test set and prints the
//! robust estimator's accuracy on it (issue 13's measures).

use crate::motion::photo::{export_set, photo_test_set};
use crate::run::RunError;
use crate::scenario::InputError;
use std::path::Path;

/// Runs `dynservo photos --out DIR`. A directory that cannot be created or
/// written is bad input, refused before the set is made.
pub fn photos(out: &Path) -> Result<(), RunError> {
    crate::run::check_output(&out.join("truth.json"), "the photo test set", true)?;
    let sets = [(182, 128), (320, 240)]
        .iter()
        .map(|&(w, h)| photo_test_set(w, h))
        .collect::<Result<Vec<_>, _>>()
        .map_err(|e| RunError::Failed(format!("photo test set: {e}")))?;
    let evals = export_set(out, &sets)
        .map_err(|e| RunError::Input(InputError::plain(out.display().to_string(), e)))?;
    println!("| image | pair | model | a1,a4 error % | a2,a3,a5,a6 error % of largest | FOE direction error ° | sign-count FOE ° | flow sd px |");
    println!("|---|---|---|---:|---:|---:|---:|---:|");
    let opt = |v: Option<f64>, d: usize| v.map_or("-".to_string(), |v| format!("{v:.d$}"));
    for (p, e) in sets.iter().flatten().zip(&evals) {
        let size = format!("{}×{}", p.cam.width, p.cam.height);
        let model = format!("{:?}", e.model).to_lowercase();
        match e.accuracy {
            Some(a) => println!(
                "| {size} | {} | {model} | {:.2} | {:.2} | {} | {} | {} |",
                p.name(),
                a.translation_rel * 100.0,
                a.linear_rel * 100.0,
                opt(a.foe_deg, 1),
                opt(e.sign_count_foe_deg, 0),
                opt(e.flow_sd_px, 4)
            ),
            None => println!(
                "| {size} | {} | {model} | {} | | | | {} |",
                p.name(),
                e.params.as_ref().err().map_or("-", |d| d.code()),
                opt(e.flow_sd_px, 4)
            ),
        }
    }
    println!(
        "wrote {} pairs and truth.json to {}",
        evals.len(),
        out.display()
    );
    Ok(())
}
