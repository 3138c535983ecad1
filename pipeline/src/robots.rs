//! Robot models for stages and commands: a shipped model by name, a TOML
//! model file, or a URDF file whose meshes are resolved next to it.
//!
//! urdf-rs resolves no `package://` paths, so mesh references are looked up
//! relative to the URDF file's folder, with any `package://<pkg>/` prefix
//! stripped.

use crate::data::{Fingerprint, InputData};
use spindle_geometry::urdf::{self, UrdfOptions};
use spindle_geometry::RobotModel;
use std::path::Path;

/// A loaded robot and the fingerprint of what it was loaded from.
pub struct LoadedRobot {
    /// The model.
    pub model: RobotModel,
    /// Hash of the model's source (name or file bytes, meshes included).
    pub fingerprint: blake3::Hash,
}

/// Loads a robot from a model name or a file path (TOML or URDF by extension).
pub fn load(spec: &str) -> Result<LoadedRobot, String> {
    let path = Path::new(spec);
    if path.is_file() {
        let format = match path.extension().and_then(|e| e.to_str()) {
            Some("urdf") => "urdf",
            _ => "toml",
        };
        load_file(path, format)
    } else if RobotModel::shipped(spec).is_ok() || !spec.contains(['/', '.']) {
        load_shipped(spec)
    } else {
        Err(format!("{spec}: no such robot model file"))
    }
}

/// Loads a robot from a stage input (a `model = ...` source or a file).
pub fn from_input(input: &InputData) -> Result<LoadedRobot, String> {
    match input {
        InputData::Model(name) => load_shipped(name),
        InputData::Path { path, format } => load_file(path, format),
        InputData::Table(t) => Err(format!("{}: a table is not a robot model", t.origin)),
    }
}

fn load_shipped(name: &str) -> Result<LoadedRobot, String> {
    let model = RobotModel::shipped(name).map_err(|e| format!("robot '{name}': {e}"))?;
    Ok(LoadedRobot {
        model,
        fingerprint: Fingerprint::new().bytes(b"shipped").bytes(name.as_bytes()).finish(),
    })
}

fn load_file(path: &Path, format: &str) -> Result<LoadedRobot, String> {
    let origin = path.display().to_string();
    let text = std::fs::read_to_string(path).map_err(|e| format!("{origin}: {e}"))?;
    match format {
        "urdf" => {
            let dir = path.parent().unwrap_or(Path::new("."));
            let read = std::cell::RefCell::new(Fingerprint::new().bytes(text.as_bytes()));
            let resolver = |reference: &str| -> Result<Vec<u8>, String> {
                let rel = reference
                    .strip_prefix("package://")
                    .map_or(reference, |r| r.split_once('/').map_or(r, |(_, rest)| rest));
                let file = dir.join(rel);
                let bytes = std::fs::read(&file).map_err(|e| format!("{}: {e}", file.display()))?;
                read.replace_with(|f| std::mem::take(f).bytes(rel.as_bytes()).bytes(&bytes));
                Ok(bytes)
            };
            let import = urdf::load(&text, &origin, &resolver, &UrdfOptions::default()).map_err(|e| e.to_string())?;
            Ok(LoadedRobot {
                model: import.model,
                fingerprint: read.into_inner().finish(),
            })
        }
        _ => {
            let model = RobotModel::from_toml(&text, &origin).map_err(|e| e.to_string())?;
            Ok(LoadedRobot {
                model,
                fingerprint: Fingerprint::new().bytes(text.as_bytes()).finish(),
            })
        }
    }
}
