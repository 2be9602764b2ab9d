//! The material library: every Table A1 entry, the structure → material mapping and the
//! membrane thickness defaults, loaded from `resources/materials.json` (embedded) and
//! optionally overridden from a user's JSON file of the same layout.
//!
//! Layout (all keys optional in an override file):
//!
//! ```json
//! { "about": "...", "units": "...",
//!   "materials": { "brain_grey": { "model": "ogden", "density": 1040.0, ... } },
//!   "structures_about": "...",
//!   "structures": { "cerebrum_grey_matter": "brain_grey" },
//!   "membrane_thickness": { "about": "...", "values_m": { "dura_mater": 0.001 } } }
//! ```
//!
//! An override replaces whole material entries, single structure mappings and single
//! thickness values; everything is validated after merging.

use std::collections::BTreeMap;
use std::path::Path;

use serde_json::Value;

use super::error::MaterialError;
use super::spec::MaterialSpec;
use super::Material;

/// The embedded default library (`resources/materials.json`).
pub const DEFAULT_LIBRARY_JSON: &str = include_str!("../../resources/materials.json");

/// Validated materials with their specs, the structure mapping and membrane thicknesses.
#[derive(Debug, Clone)]
pub struct MaterialLibrary {
    specs: BTreeMap<String, MaterialSpec>,
    materials: BTreeMap<String, Material>,
    structures: BTreeMap<String, String>,
    thickness: BTreeMap<String, f64>,
}

impl Default for MaterialLibrary {
    /// The embedded library. Its validity is checked by the crate's tests, so this cannot
    /// fail for a released build.
    fn default() -> Self {
        Self::builtin().expect("embedded resources/materials.json is valid (checked by tests)")
    }
}

fn json_err(file: &str, entry: &str, message: impl ToString) -> MaterialError {
    MaterialError::Json {
        file: file.to_string(),
        entry: entry.to_string(),
        message: message.to_string(),
    }
}

impl MaterialLibrary {
    /// Loads the embedded library.
    pub fn builtin() -> Result<Self, MaterialError> {
        let empty = Self {
            specs: BTreeMap::new(),
            materials: BTreeMap::new(),
            structures: BTreeMap::new(),
            thickness: BTreeMap::new(),
        };
        empty.with_overrides_from_str(DEFAULT_LIBRARY_JSON, "<embedded materials.json>")
    }

    /// The embedded library with the entries of the user's JSON file `path` overriding it.
    /// Errors name the file and the entry.
    pub fn from_file(path: impl AsRef<Path>) -> Result<Self, MaterialError> {
        let path = path.as_ref();
        let text = std::fs::read_to_string(path).map_err(|source| MaterialError::Io {
            path: path.to_path_buf(),
            source,
        })?;
        Self::builtin()?.with_overrides_from_str(&text, &path.display().to_string())
    }

    /// Applies the overrides in the JSON `text` (named `file` in errors) and revalidates.
    pub fn with_overrides_from_str(
        mut self,
        text: &str,
        file: &str,
    ) -> Result<Self, MaterialError> {
        let doc: Value = serde_json::from_str(text).map_err(|e| json_err(file, "<document>", e))?;
        let top = doc
            .as_object()
            .ok_or_else(|| json_err(file, "<document>", "top level must be a JSON object"))?;
        for (k, v) in top {
            match k.as_str() {
                "about" | "units" | "structures_about" => {}
                "materials" => {
                    let obj = v
                        .as_object()
                        .ok_or_else(|| json_err(file, "materials", "must be an object"))?;
                    for (key, entry) in obj {
                        let name = format!("materials.{key}");
                        let spec: MaterialSpec = serde_json::from_value(entry.clone())
                            .map_err(|e| json_err(file, &name, e))?;
                        let built = spec.build(key).map_err(|e| json_err(file, &name, e))?;
                        self.specs.insert(key.clone(), spec);
                        self.materials.insert(key.clone(), built);
                    }
                }
                "structures" => {
                    let obj = v
                        .as_object()
                        .ok_or_else(|| json_err(file, "structures", "must be an object"))?;
                    for (s, m) in obj {
                        let m = m.as_str().ok_or_else(|| {
                            json_err(
                                file,
                                &format!("structures.{s}"),
                                "must be a material key string",
                            )
                        })?;
                        self.structures.insert(s.clone(), m.to_string());
                    }
                }
                "membrane_thickness" => {
                    let obj = v
                        .as_object()
                        .ok_or_else(|| json_err(file, "membrane_thickness", "must be an object"))?;
                    for (k2, v2) in obj {
                        match k2.as_str() {
                            "about" => {}
                            "values_m" => {
                                let vals = v2.as_object().ok_or_else(|| {
                                    json_err(
                                        file,
                                        "membrane_thickness.values_m",
                                        "must be an object",
                                    )
                                })?;
                                for (s, t) in vals {
                                    let name = format!("membrane_thickness.values_m.{s}");
                                    let t = t.as_f64().ok_or_else(|| {
                                        json_err(file, &name, "must be a number (metres)")
                                    })?;
                                    if !(t.is_finite() && t > 0.0 && t < 0.05) {
                                        return Err(json_err(
                                            file,
                                            &name,
                                            format!("thickness {t} m must be in (0, 0.05) m"),
                                        ));
                                    }
                                    self.thickness.insert(s.clone(), t);
                                }
                            }
                            other => {
                                return Err(json_err(
                                    file,
                                    &format!("membrane_thickness.{other}"),
                                    "unknown key (expected about, values_m)",
                                ))
                            }
                        }
                    }
                }
                other => {
                    return Err(json_err(
                        file,
                        other,
                        "unknown top-level key (expected about, units, materials, \
                         structures_about, structures, membrane_thickness)",
                    ))
                }
            }
        }
        for (s, m) in &self.structures {
            if !self.materials.contains_key(m) {
                return Err(json_err(
                    file,
                    &format!("structures.{s}"),
                    MaterialError::UnmappedStructure {
                        structure: s.clone(),
                        material: m.clone(),
                    },
                ));
            }
        }
        Ok(self)
    }

    /// The built material `key`.
    pub fn get(&self, key: &str) -> Result<&Material, MaterialError> {
        self.materials
            .get(key)
            .ok_or_else(|| MaterialError::UnknownMaterial {
                name: key.to_string(),
                known: self.keys().collect::<Vec<_>>().join(", "),
            })
    }

    /// The spec (parameters as in the JSON) of material `key`.
    pub fn spec(&self, key: &str) -> Result<&MaterialSpec, MaterialError> {
        self.specs
            .get(key)
            .ok_or_else(|| MaterialError::UnknownMaterial {
                name: key.to_string(),
                known: self.keys().collect::<Vec<_>>().join(", "),
            })
    }

    /// Material keys, sorted.
    pub fn keys(&self) -> impl Iterator<Item = &str> {
        self.materials.keys().map(String::as_str)
    }

    /// The structure → material-key mapping.
    pub fn structures(&self) -> &BTreeMap<String, String> {
        &self.structures
    }

    /// Material key and material of structure `structure` (e.g. `brain_grey_matter_cerebrum`).
    pub fn material_for_structure(
        &self,
        structure: &str,
    ) -> Result<(&str, &Material), MaterialError> {
        let key = self
            .structures
            .get(structure)
            .ok_or_else(|| MaterialError::UnknownMaterial {
                name: format!("structure {structure}"),
                known: self
                    .structures
                    .keys()
                    .cloned()
                    .collect::<Vec<_>>()
                    .join(", "),
            })?;
        Ok((key.as_str(), self.get(key)?))
    }

    /// Default membrane thickness (m) of a shell structure, if it has one. These are
    /// assumptions (the paper's Table A2 is missing), not the paper's values.
    pub fn membrane_thickness(&self, structure: &str) -> Option<f64> {
        self.thickness.get(structure).copied()
    }

    /// All membrane thickness defaults (m).
    pub fn membrane_thicknesses(&self) -> &BTreeMap<String, f64> {
        &self.thickness
    }
}
