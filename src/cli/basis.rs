//! `armlab train-basis`: Neural-Fly's basis from a recipe file, written as the basis file the
//! controller reads (`bases/NAME.json` for the committed ones).

use super::args::TrainBasisArgs;
use super::commands::output_file;
use crate::error::Result;
use crate::registry::Registry;

impl TrainBasisArgs {
    /// Train the basis and write it (to `--out`, or beside the recipe with `.json`), then print
    /// what the training measured.
    pub fn run(self, reg: &Registry) -> Result<()> {
        let out = self
            .out
            .clone()
            .unwrap_or_else(|| self.recipe.with_extension("json"));
        output_file(&out)?;
        let basis = crate::experiment::basis::train_from_recipe(&self.recipe, reg)?;
        crate::output::files::write_atomic(&out, basis.to_json().as_bytes())?;
        let r = &basis.report;
        println!(
            "{}: {} conditions, {} samples; held-out residual RMS {:.4} N·m, left by the basis with per-condition coefficients {:.4} N·m before training, {:.4} N·m after",
            out.display(),
            r.conditions,
            r.samples,
            r.residual_rms_nm,
            r.fit_rms_before_nm,
            r.fit_rms_after_nm
        );
        Ok(())
    }
}
