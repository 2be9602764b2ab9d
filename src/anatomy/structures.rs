//! The structure table: the 33 structures of the paper's Table 1.
//!
//! Each structure has a stable id (its Table 1 number, which is also its value in the label
//! volume), a snake_case key, a display name, a default material key (see
//! `resources/materials.json` and `shared/design/materials.md`) and a display colour.
//! Membranes (dura mater, falx, tentorium, sclera, venous-sinus walls) never occupy voxels:
//! they are interfaces that the mesher turns into shell elements, described by a
//! [`MembraneRule`].

use std::collections::HashSet;
use std::path::Path;

use serde::{Deserialize, Serialize};

/// The structure table shipped in `resources/structures.json`.
pub const DEFAULT_STRUCTURES_JSON: &str = include_str!("../../resources/structures.json");

/// Errors of the structure table.
#[derive(Debug, thiserror::Error)]
pub enum StructureError {
    /// The file could not be read.
    #[error("{path}: {source}")]
    Io {
        /// The file.
        path: String,
        /// The operating-system error.
        source: std::io::Error,
    },
    /// The JSON does not parse into a structure table.
    #[error("{origin}: not a structure table: {reason}")]
    Parse {
        /// Where the JSON came from.
        origin: String,
        /// The parser's message (with line and column).
        reason: String,
    },
    /// The table parses but is inconsistent.
    #[error("{origin}: structure {structure}: {reason}")]
    Invalid {
        /// Where the JSON came from.
        origin: String,
        /// The offending structure (key or id).
        structure: String,
        /// What is wrong.
        reason: String,
    },
}

/// How a membrane is placed: which interface of the model becomes shell elements.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum MembraneRule {
    /// The interface between voxels of structures `a` and voxels of structures `b`
    /// (`"*"` in `b` means any other structure, background included).
    StructureInterface {
        /// Structure keys on one side.
        a: Vec<String>,
        /// Structure keys on the other side, or `["*"]`.
        b: Vec<String>,
        /// Human-readable description.
        #[serde(default)]
        note: String,
    },
    /// The interface between intracranial compartments `a` and `b` of the compartment
    /// volume (1 = supratentorial left, 2 = supratentorial right, 3 = infratentorial).
    CompartmentInterface {
        /// Compartment ids on one side.
        a: Vec<u8>,
        /// Compartment ids on the other side.
        b: Vec<u8>,
        /// Human-readable description.
        #[serde(default)]
        note: String,
    },
}

/// One entry of the structure table.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Structure {
    /// Stable id: the Table 1 number and the label value in the label volume.
    pub id: u8,
    /// Stable snake_case key.
    pub key: String,
    /// Display name (Table 1 wording).
    pub name: String,
    /// Default material key in the material library.
    pub material: String,
    /// Display colour, sRGB.
    pub colour: [u8; 3],
    /// Present for membranes: how the mesher places the shell elements. Membranes never
    /// occupy voxels of the label volume.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub membrane: Option<MembraneRule>,
}

impl Structure {
    /// Whether this structure is a membrane (shell elements on an interface).
    pub fn is_membrane(&self) -> bool {
        self.membrane.is_some()
    }
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct TableFile {
    format: String,
    version: u32,
    #[serde(default)]
    source: String,
    #[serde(default)]
    compartments: std::collections::BTreeMap<String, String>,
    structures: Vec<Structure>,
}

/// The structure table: lookup by id and by key.
#[derive(Clone, Debug, PartialEq)]
pub struct StructureTable {
    structures: Vec<Structure>,
    by_id: Vec<Option<usize>>,
    compartments: std::collections::BTreeMap<String, String>,
    source: String,
}

impl StructureTable {
    /// The shipped table (33 structures of Table 1).
    pub fn default_table() -> Self {
        Self::from_json(DEFAULT_STRUCTURES_JSON, "resources/structures.json")
            .expect("the shipped structure table is valid (checked by a test)")
    }

    /// Read a table from a JSON file.
    pub fn from_file(path: &Path) -> Result<Self, StructureError> {
        let text = std::fs::read_to_string(path).map_err(|source| StructureError::Io {
            path: path.display().to_string(),
            source,
        })?;
        Self::from_json(&text, &path.display().to_string())
    }

    /// Parse and validate a table; `origin` names the source in errors.
    ///
    /// Checks: format tag and version, ids in 1..=255 and unique, keys unique, non-empty and
    /// snake_case, membrane rules naming only existing, non-membrane structures.
    pub fn from_json(text: &str, origin: &str) -> Result<Self, StructureError> {
        let file: TableFile = serde_json::from_str(text).map_err(|e| StructureError::Parse {
            origin: origin.to_string(),
            reason: e.to_string(),
        })?;
        let invalid = |structure: &str, reason: String| StructureError::Invalid {
            origin: origin.to_string(),
            structure: structure.to_string(),
            reason,
        };
        if file.format != "headmodel-structures" || file.version != 1 {
            return Err(invalid(
                "(table)",
                format!(
                    "format \"{}\" version {} is not \"headmodel-structures\" version 1",
                    file.format, file.version
                ),
            ));
        }
        let mut by_id = vec![None; 256];
        let mut keys = HashSet::new();
        for (n, s) in file.structures.iter().enumerate() {
            if s.id == 0 {
                return Err(invalid(&s.key, "id 0 is reserved for background".into()));
            }
            if by_id[s.id as usize].replace(n).is_some() {
                return Err(invalid(&s.key, format!("id {} is used twice", s.id)));
            }
            let snake = !s.key.is_empty()
                && s.key
                    .chars()
                    .all(|c| c.is_ascii_lowercase() || c.is_ascii_digit() || c == '_');
            if !snake {
                return Err(invalid(
                    &format!("id {}", s.id),
                    format!("key \"{}\" is not a non-empty snake_case name", s.key),
                ));
            }
            if !keys.insert(s.key.clone()) {
                return Err(invalid(&s.key, "key is used twice".into()));
            }
            if s.material.is_empty() {
                return Err(invalid(&s.key, "material key is empty".into()));
            }
        }
        let solid: HashSet<&str> = file
            .structures
            .iter()
            .filter(|s| !s.is_membrane())
            .map(|s| s.key.as_str())
            .collect();
        for s in &file.structures {
            match &s.membrane {
                Some(MembraneRule::StructureInterface { a, b, .. }) => {
                    for k in a.iter().chain(b.iter()) {
                        if k != "*" && !solid.contains(k.as_str()) {
                            return Err(invalid(
                                &s.key,
                                format!("membrane names \"{k}\", which is not a volume structure"),
                            ));
                        }
                    }
                    if a.is_empty() || b.is_empty() {
                        return Err(invalid(&s.key, "membrane has an empty side".into()));
                    }
                }
                Some(MembraneRule::CompartmentInterface { a, b, .. })
                    if a.is_empty() || b.is_empty() || a.iter().any(|x| b.contains(x)) =>
                {
                    return Err(invalid(
                        &s.key,
                        format!("compartment sides {a:?} and {b:?} must be non-empty and disjoint"),
                    ));
                }
                Some(MembraneRule::CompartmentInterface { .. }) => {}
                None => {}
            }
        }
        Ok(Self {
            structures: file.structures,
            by_id,
            compartments: file.compartments,
            source: file.source,
        })
    }

    /// All structures, in table order.
    pub fn structures(&self) -> &[Structure] {
        &self.structures
    }

    /// The structure with label `id`.
    pub fn by_id(&self, id: u8) -> Option<&Structure> {
        self.by_id[id as usize].map(|n| &self.structures[n])
    }

    /// The structure with key `key`.
    pub fn by_key(&self, key: &str) -> Option<&Structure> {
        self.structures.iter().find(|s| s.key == key)
    }

    /// The label id of `key`, or an error naming the unknown key.
    pub fn id(&self, key: &str) -> Result<u8, StructureError> {
        self.by_key(key)
            .map(|s| s.id)
            .ok_or_else(|| StructureError::Invalid {
                origin: "structure table".into(),
                structure: key.to_string(),
                reason: "no structure has this key".into(),
            })
    }

    /// Compartment names by id (as strings, JSON object keys).
    pub fn compartments(&self) -> &std::collections::BTreeMap<String, String> {
        &self.compartments
    }

    /// Where the table comes from.
    pub fn source(&self) -> &str {
        &self.source
    }

    /// Serialise to the JSON format read by [`StructureTable::from_json`].
    pub fn to_json(&self) -> String {
        let v = serde_json::json!({
            "format": "headmodel-structures",
            "version": 1,
            "source": self.source,
            "compartments": self.compartments,
            "structures": self.structures,
        });
        serde_json::to_string_pretty(&v).expect("structure table serialises")
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn shipped_table_has_all_33_structures_of_table_1() {
        let t = StructureTable::default_table();
        assert_eq!(t.structures().len(), 33);
        for id in 1..=33u8 {
            assert!(t.by_id(id).is_some(), "Table 1 number {id} missing");
        }
        let membranes: Vec<&str> = t
            .structures()
            .iter()
            .filter(|s| s.is_membrane())
            .map(|s| s.key.as_str())
            .collect();
        assert_eq!(
            membranes,
            [
                "falx_cerebri",
                "tentorium_cerebelli",
                "venous_sinus_walls",
                "dura_mater",
                "sclera"
            ]
        );
        assert_eq!(t.id("cerebrum_white_matter").unwrap(), 14);
        assert_eq!(t.by_id(14).unwrap().material, "brain_white");
    }

    #[test]
    fn round_trips_through_json() {
        let t = StructureTable::default_table();
        let again = StructureTable::from_json(&t.to_json(), "round trip").unwrap();
        assert_eq!(t, again);
    }

    #[test]
    fn rejects_inconsistent_tables() {
        let base = r#"{"format":"headmodel-structures","version":1,"structures":[
            {"id":1,"key":"a","name":"A","material":"m","colour":[0,0,0]},
            {"id":ID,"key":"KEY","name":"B","material":"m","colour":[0,0,0]MEM}]}"#;
        let make = |id: &str, key: &str, mem: &str| {
            base.replace("ID", id)
                .replace("KEY", key)
                .replace("MEM", mem)
        };
        assert!(StructureTable::from_json(&make("2", "b", ""), "t").is_ok());
        let dup = StructureTable::from_json(&make("1", "b", ""), "t").unwrap_err();
        assert!(dup.to_string().contains("id 1 is used twice"), "{dup}");
        let key = StructureTable::from_json(&make("2", "a", ""), "t").unwrap_err();
        assert!(key.to_string().contains("key is used twice"), "{key}");
        let zero = StructureTable::from_json(&make("0", "b", ""), "t").unwrap_err();
        assert!(zero.to_string().contains("reserved"), "{zero}");
        let bad = StructureTable::from_json(&make("2", "B b", ""), "t").unwrap_err();
        assert!(bad.to_string().contains("snake_case"), "{bad}");
        let mem = make(
            "2",
            "b",
            r#","membrane":{"kind":"structure_interface","a":["zz"],"b":["*"]}"#,
        );
        let e = StructureTable::from_json(&mem, "t").unwrap_err();
        assert!(e.to_string().contains("\"zz\""), "{e}");
        let parse = StructureTable::from_json("{", "file.json").unwrap_err();
        assert!(parse.to_string().starts_with("file.json:"), "{parse}");
        let big = StructureTable::from_json(&make("300", "b", ""), "t").unwrap_err();
        assert!(big.to_string().contains("t:"), "{big}");
    }
}
