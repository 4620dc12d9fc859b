//! Loading models by file extension.

use anyhow::{Context, Result, bail};
use digitus_model::{Mechanism, MechanismKind, Model, hand};
use std::path::Path;

/// The model named on the command line, or the embedded default hand.
pub fn model(path: Option<&Path>) -> Result<Model> {
    let Some(path) = path else {
        return Ok(hand::default_hand());
    };
    match path.extension().and_then(|e| e.to_str()) {
        Some("toml") => Ok(digitus_model::file::read(path)?),
        Some("urdf") => from_urdf(path),
        Some("osim") => {
            let imp = digitus_osim::import_file(path)?;
            if imp.is_partial() {
                let n = imp.report.iter().filter(|r| r.mechanics).count();
                bail!(
                    "{}: {n} elements that change the mechanics could not be imported (see `digitus import-osim {} --allow-partial --out model.toml`)",
                    path.display(),
                    path.display()
                );
            }
            Ok(imp.model)
        }
        _ => bail!(
            "{}: unknown model file type (expected .toml, .urdf or .osim)",
            path.display()
        ),
    }
}

/// A model from a URDF skeleton: no subject size (so it cannot be scaled
/// until one is added), gravity as for the digitus forearm frame, pronated.
pub fn from_urdf(path: &Path) -> Result<Model> {
    let skeleton = digitus_urdf::from_urdf_file(path)?;
    let name = path
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_else(|| "urdf model".into());
    let model = Model {
        name,
        subject: None,
        skeleton,
        mechanisms: vec![Mechanism {
            name: "gravity".into(),
            enabled: true,
            kind: MechanismKind::Gravity(digitus_model::Gravity::Forearm(
                digitus_model::ForearmOrientation::Pronated,
            )),
        }],
        obstacles: Vec::new(),
        muscles: Vec::new(),
    };
    model.compile().with_context(|| {
        format!(
            "{}: the URDF does not form a valid skeleton",
            path.display()
        )
    })?;
    Ok(model)
}
