//! From the mesher's [`crate::mesh::Mesh`] to the solver's plain arrays.
//!
//! Every solid element's structure id is looked up in the [`StructureTable`] (id → key) and
//! the key in the [`MaterialLibrary`] ([`MaterialLibrary::material_for_structure`]: key →
//! material key and built material). One [`Solid`] is kept per *material key* used (so the
//! skull tables of several structures sharing a key share one entry), in order of first
//! use by ascending element index; each solid element gets the index of its material. Node
//! coordinates and connectivity are copied unchanged (same node and element numbering, so
//! the mesher's facets, sets and node indices stay valid for the solver): a hex8 mesh
//! fills the solver's `hex`/`hex_material`, a tet4 mesh its `tet`/`tet_material` (C3D4
//! order in both). A mixed-order tet mesh ([`mesh::Solids::Tet10`]) is split: its linear
//! elements go, in mesh order, to `tet`, its quadratic ones to `tet10` (corners then the
//! six mid-edge nodes, C3D10 order) with the mesh's mid-side ties as the solver's `ties`;
//! [`mixed_element_index`] gives each mesher element's place.
//!
//! Transversely isotropic materials read their local axis 3 from the material point state:
//! those elements get `PointState::with_axis(material_axis[e])` as their initial state
//! ([`SolverInput::hex_points`] or [`SolverInput::tet_points`], put into the state by
//! [`SolverInput::into_model`]); an
//! element of such a material without an axis is an error. A solid element whose structure
//! maps to a membrane material is an error naming the structure.
//!
//! **Membrane shells** ([`super::membrane`]) are converted by default
//! ([`ConversionOptions::membranes`]): each shell's structure key gives its membrane
//! material ([`MaterialLibrary::material_for_structure`]) and reference thickness
//! ([`MaterialLibrary::membrane_thickness`]; the library's defaults are documented
//! assumptions, the paper's Table A2 being empty), into [`SolverInput::membranes`]
//! (same shell order as the mesh, skipped ones left out), counted per structure in
//! [`ConversionSummary::shells`]. A shell structure without a thickness is an error. A shell
//! structure whose library material is a *solid* material (the default library maps the
//! sclera to the linear-elastic `optic` entry) is skipped, as are all shells with
//! `membranes: false`: those are counted in [`ConversionSummary::skipped_shells`] with the
//! reason in [`ConversionSummary::skip_reasons`].

use std::collections::BTreeMap;

use nalgebra::Vector3;

use super::error::{invalid, ElementKind, SolverError};
use super::explicit::{Mesh, Model, Scratch, SolverConfig, SolverState};
use super::membrane::Membranes;
use crate::anatomy::StructureTable;
use crate::material::{Material, MaterialLibrary, PointState, Solid};
use crate::mesh;

/// What the conversion did, per material and per skipped membrane.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct ConversionSummary {
    /// Per material index: (material key, number of solid elements, reference volume m³ as
    /// the sum of the element volumes).
    pub materials: Vec<(String, usize, f64)>,
    /// Per structure key: number of solid elements.
    pub structures: BTreeMap<String, usize>,
    /// Per membrane structure key: number of shells simulated (in
    /// [`SolverInput::membranes`]).
    pub shells: BTreeMap<String, usize>,
    /// Per membrane structure key: number of shells skipped (not simulated).
    pub skipped_shells: BTreeMap<String, usize>,
    /// Per skipped membrane structure key: why it was skipped.
    pub skip_reasons: BTreeMap<String, String>,
    /// Elements given a local material axis (transversely isotropic materials).
    pub elements_with_axis: usize,
}

impl ConversionSummary {
    /// Total number of skipped shells.
    pub fn skipped_shell_count(&self) -> usize {
        self.skipped_shells.values().sum()
    }
    /// Total number of simulated shells.
    pub fn shell_count(&self) -> usize {
        self.shells.values().sum()
    }
}

/// Options of [`from_mesh_with`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ConversionOptions {
    /// Convert the membrane shells (default true); false skips them all (reported in
    /// [`ConversionSummary::skipped_shells`]).
    pub membranes: bool,
}

impl Default for ConversionOptions {
    /// Membranes on.
    fn default() -> Self {
        Self { membranes: true }
    }
}

/// The solver's input built from a mesher mesh: plain-array mesh, materials, initial
/// material point states, and a summary.
#[derive(Debug, Clone)]
pub struct SolverInput {
    /// Nodes and hexahedra (same numbering as the mesher's mesh), material index per
    /// hexahedron into [`Self::materials`].
    pub mesh: Mesh,
    /// One solid model per material key used.
    pub materials: Vec<Solid>,
    /// Material key of each entry of [`Self::materials`].
    pub material_keys: Vec<String>,
    /// Initial point state of each hexahedron: the default rest state, with the local axis
    /// 3 set for transversely isotropic materials (empty for a tet4 mesh).
    pub hex_points: Vec<PointState>,
    /// Initial point state of each tetrahedron, as [`Self::hex_points`] (empty for a hex8
    /// mesh).
    pub tet_points: Vec<PointState>,
    /// Initial point states (4 Gauss points) of each quadratic tetrahedron (empty unless
    /// the mesh is of mixed order).
    pub tet10_points: Vec<[PointState; 4]>,
    /// The membrane shells with their materials and thicknesses (empty when skipped).
    pub membranes: Membranes,
    /// What was converted and what was skipped.
    pub summary: ConversionSummary,
}

impl SolverInput {
    /// Builds the [`Model`] with `config` and its initial state at rest, with the material
    /// axes of [`Self::hex_points`] in place.
    pub fn into_model(self, config: SolverConfig) -> Result<(Model, SolverState), SolverError> {
        let (hp, tp, qp) = (self.hex_points, self.tet_points, self.tet10_points);
        let model = Model::with_membranes(self.mesh, self.materials, self.membranes, config)?;
        let mut state = model.initial_state();
        state.hex_points = hp;
        state.tet_points = tp;
        if !state.tet10_inner_points.is_empty() {
            // Composite tet10: the inner sub-tetrahedra take the element's axes too.
            state.tet10_inner_points = qp.clone();
        }
        state.tet10_points = qp;
        Ok((model, state))
    }
}

/// Converts `mesh` (from [`crate::mesh::build_mesh`]) with the materials of `library` and
/// the structure ids of `table`; see the module doc. Errors (as
/// [`SolverError::InvalidInput`]) name the element and structure: an id not in the table, a
/// structure with no material in the library, a membrane material on a solid element, a
/// transversely isotropic element without an axis, or mismatched array lengths.
/// Membranes are converted ([`from_mesh_with`] with the default options).
pub fn from_mesh(
    mesh: &mesh::Mesh,
    library: &MaterialLibrary,
    table: &StructureTable,
) -> Result<SolverInput, SolverError> {
    from_mesh_with(mesh, library, table, ConversionOptions::default())
}

/// [`from_mesh`] with `options` (e.g. membranes off). Errors as [`from_mesh`], and for a
/// shell structure not in the table, without a material or without a thickness.
pub fn from_mesh_with(
    mesh: &mesh::Mesh,
    library: &MaterialLibrary,
    table: &StructureTable,
    options: ConversionOptions,
) -> Result<SolverInput, SolverError> {
    let ne = mesh.solids.len();
    if mesh.structure.len() != ne {
        return Err(invalid(
            "mesh.structure",
            format!(
                "has {} entries for {ne} solid elements",
                mesh.structure.len()
            ),
        ));
    }
    if !mesh.material_axis.is_empty() && mesh.material_axis.len() != ne {
        return Err(invalid(
            "mesh.material_axis",
            format!(
                "has {} entries for {ne} solid elements",
                mesh.material_axis.len()
            ),
        ));
    }
    // Per structure id: the material index (resolved once per id).
    let mut by_id: [Option<u32>; 256] = [None; 256];
    let mut materials: Vec<Solid> = Vec::new();
    let mut keys: Vec<String> = Vec::new();
    let mut summary = ConversionSummary::default();
    let mut solid_material = Vec::with_capacity(ne);
    let mut points = Vec::with_capacity(ne);
    for (e, &sid) in mesh.structure.iter().enumerate() {
        let structure = table.by_id(sid).ok_or_else(|| {
            invalid(
                format!("element {e}"),
                format!("structure id {sid} is not in the structure table"),
            )
        })?;
        let m = match by_id[sid as usize] {
            Some(m) => m,
            None => {
                let (key, material) =
                    library
                        .material_for_structure(&structure.key)
                        .map_err(|err| {
                            invalid(format!("structure {}", structure.key), err.to_string())
                        })?;
                let Material::Solid(solid) = material else {
                    return Err(invalid(
                        format!("structure {} (element {e})", structure.key),
                        format!(
                            "material {key} is a membrane material; solid elements need a solid material"
                        ),
                    ));
                };
                let m = match keys.iter().position(|k| k == key) {
                    Some(i) => i as u32,
                    None => {
                        keys.push(key.to_string());
                        materials.push(solid.clone());
                        summary.materials.push((key.to_string(), 0, 0.0));
                        (keys.len() - 1) as u32
                    }
                };
                by_id[sid as usize] = Some(m);
                m
            }
        };
        solid_material.push(m);
        let entry = &mut summary.materials[m as usize];
        entry.1 += 1;
        entry.2 += mesh.element_volume(e);
        *summary.structures.entry(structure.key.clone()).or_insert(0) += 1;
        if matches!(materials[m as usize], Solid::TransverselyIsotropic(_)) {
            let axis = mesh.material_axis.get(e).copied().flatten().ok_or_else(|| {
                invalid(
                    format!("structure {} (element {e})", structure.key),
                    format!(
                        "material {} is transversely isotropic but the mesh gives the element no material axis",
                        keys[m as usize]
                    ),
                )
            })?;
            let p = PointState::with_axis(Vector3::from(axis)).map_err(|err| {
                invalid(
                    format!("structure {} (element {e})", structure.key),
                    err.to_string(),
                )
            })?;
            points.push(p);
            summary.elements_with_axis += 1;
        } else {
            points.push(PointState::default());
        }
    }
    let membranes = convert_shells(mesh, library, table, options, &mut summary)?;
    let mut tet10_points = Vec::new();
    let (solver_mesh, hex_points, tet_points) =
        match &mesh.solids {
            mesh::Solids::Hex8(hex) => (
                Mesh {
                    nodes: mesh.nodes.clone(),
                    hex: hex.clone(),
                    hex_material: solid_material,
                    ..Mesh::default()
                },
                points,
                Vec::new(),
            ),
            mesh::Solids::Tet4(tet) => (
                Mesh {
                    nodes: mesh.nodes.clone(),
                    tet: tet.clone(),
                    tet_material: solid_material,
                    ..Mesh::default()
                },
                Vec::new(),
                points,
            ),
            mesh::Solids::Tet10(mixed) => {
                if mixed.midside.len() != mixed.corners.len() {
                    return Err(invalid(
                        "mesh.solids (tet10)",
                        format!(
                            "{} mid-side entries for {} elements",
                            mixed.midside.len(),
                            mixed.corners.len()
                        ),
                    ));
                }
                let mut m = Mesh {
                    nodes: mesh.nodes.clone(),
                    ties: mesh.midside_ties.clone(),
                    ..Mesh::default()
                };
                let mut tp = Vec::new();
                for (e, (c, mid)) in mixed.corners.iter().zip(&mixed.midside).enumerate() {
                    match mid {
                        None => {
                            m.tet.push(*c);
                            m.tet_material.push(solid_material[e]);
                            tp.push(points[e]);
                        }
                        Some(mid) => {
                            m.tet10.push(std::array::from_fn(|i| {
                                if i < 4 {
                                    c[i]
                                } else {
                                    mid[i - 4]
                                }
                            }));
                            m.tet10_material.push(solid_material[e]);
                            tet10_points.push([points[e]; 4]);
                        }
                    }
                }
                (m, Vec::new(), tp)
            }
        };
    Ok(SolverInput {
        mesh: solver_mesh,
        materials,
        material_keys: keys,
        hex_points,
        tet_points,
        tet10_points,
        membranes,
        summary,
    })
}

/// The shells of `mesh` with their membrane materials and thicknesses (module doc).
fn convert_shells(
    mesh: &mesh::Mesh,
    library: &MaterialLibrary,
    table: &StructureTable,
    options: ConversionOptions,
    summary: &mut ConversionSummary,
) -> Result<Membranes, SolverError> {
    let mut out = Membranes::default();
    // Per structure id: None = skip, Some((structure index, material index, thickness)).
    let mut by_id: [Option<Option<(u32, u32, f64)>>; 256] = [None; 256];
    for (i, s) in mesh.shells.iter().enumerate() {
        let sid = s.structure;
        let st = table.by_id(sid).ok_or_else(|| {
            invalid(
                format!("shell {i}"),
                format!("structure id {sid} is not in the structure table"),
            )
        })?;
        let entry = match by_id[sid as usize] {
            Some(e) => e,
            None => {
                let e = if !options.membranes {
                    summary
                        .skip_reasons
                        .insert(st.key.clone(), "membranes off (ConversionOptions)".into());
                    None
                } else {
                    let (mkey, material) = library
                        .material_for_structure(&st.key)
                        .map_err(|err| invalid(format!("structure {}", st.key), err.to_string()))?;
                    match material {
                        Material::Membrane(m) => {
                            let t = library.membrane_thickness(&st.key).ok_or_else(|| {
                                invalid(
                                    format!("structure {} (shell {i})", st.key),
                                    "the material library gives no membrane thickness",
                                )
                            })?;
                            let mi = match out.material_keys.iter().position(|k| k == mkey) {
                                Some(k) => k as u32,
                                None => {
                                    out.material_keys.push(mkey.to_string());
                                    out.materials.push(m.clone());
                                    (out.materials.len() - 1) as u32
                                }
                            };
                            out.structure_keys.push(st.key.clone());
                            Some(((out.structure_keys.len() - 1) as u32, mi, t))
                        }
                        Material::Solid(_) => {
                            summary.skip_reasons.insert(
                                st.key.clone(),
                                format!(
                                    "material {mkey} is a solid material, not a membrane (the solver has no plane-stress form of solid materials)"
                                ),
                            );
                            None
                        }
                    }
                };
                by_id[sid as usize] = Some(e);
                e
            }
        };
        match entry {
            Some((si, mi, t)) => {
                out.shells.push(s.nodes);
                out.structure.push(si);
                out.material.push(mi);
                out.thickness.push(t);
                *summary.shells.entry(st.key.clone()).or_insert(0) += 1;
            }
            None => *summary.skipped_shells.entry(st.key.clone()).or_insert(0) += 1,
        }
    }
    Ok(out)
}

/// Mass (kg) added by mass scaling per structure key: Σ over the solid elements of each
/// structure of [`Model::hex_added_mass`] (hex8 meshes) or [`Model::tet_added_mass`]
/// (tet4 meshes), plus the membrane shells' [`Model::shell_added_mass`] under their
/// structure keys ([`Membranes::structure_key`]), the structure of element e being
/// `table.by_id(mesh.structure[e])` (the model built from `mesh` by [`from_mesh`], so the
/// numbering is the same). Every structure with elements appears (0 when nothing was added);
/// the map is empty when the model has no mass scaling. Errors when the element counts
/// differ or an id is not in the table.
pub fn added_mass_per_structure(
    mesh: &mesh::Mesh,
    table: &StructureTable,
    model: &Model,
) -> Result<BTreeMap<String, f64>, SolverError> {
    if model.mass_scaling().is_none() {
        return Ok(BTreeMap::new());
    }
    let mixed;
    let values = match &mesh.solids {
        mesh::Solids::Hex8(_) => model.hex_added_mass(),
        mesh::Solids::Tet4(_) => model.tet_added_mass(),
        mesh::Solids::Tet10(_) => {
            mixed = mixed_values(
                mesh,
                model,
                model.tet_added_mass(),
                model.tet10_added_mass(),
            )?;
            &mixed[..]
        }
    };
    let mut out = per_structure(mesh, table, model, values)?;
    // Membrane shells, by their own structure keys.
    let mem = model.membranes();
    for (s, &dm) in model.shell_added_mass().iter().enumerate() {
        *out.entry(mem.structure_key(s).to_string()).or_insert(0.0) += dm;
    }
    Ok(out)
}

/// Stored hourglass energy (J) per structure key at the last force evaluation in
/// `scratch`: Σ over the hexahedra of each structure of
/// [`super::Scratch::hex_hourglass_energy`] (numbering as in [`added_mass_per_structure`];
/// tetrahedra have no hourglass modes, so a tet4 mesh gives 0 for every structure).
/// Every structure with elements appears. Errors as [`added_mass_per_structure`].
pub fn hourglass_per_structure(
    mesh: &mesh::Mesh,
    table: &StructureTable,
    model: &Model,
    scratch: &Scratch,
) -> Result<BTreeMap<String, f64>, SolverError> {
    match mesh.solids {
        mesh::Solids::Hex8(_) => per_structure(mesh, table, model, scratch.hex_hourglass_energy()),
        mesh::Solids::Tet4(_) | mesh::Solids::Tet10(_) => {
            let zeros = vec![0.0; mesh.solids.len()];
            per_structure(mesh, table, model, &zeros)
        }
    }
}

/// The structure id of every solid element of the solver's mesh built by [`from_mesh`], in
/// the solver's global element order (hexahedra, tetrahedra, then quadratic tetrahedra;
/// the order of [`crate::injury::Selection`] indices): `mesh.structure` itself for hex8
/// and tet4 meshes; for a mixed-order mesh the linear elements, then the quadratic ones,
/// each in mesher order ([`mixed_element_index`]).
pub fn solver_structure(mesh: &mesh::Mesh) -> Vec<u8> {
    let mut out = vec![0u8; mesh.structure.len()];
    for (&g, &id) in solver_element_index(mesh).iter().zip(&mesh.structure) {
        out[g as usize] = id;
    }
    out
}

/// Where each element of a mixed-order mesh ([`mesh::Solids::Tet10`]) went in the solver's
/// mesh built by [`from_mesh`]: `(ElementKind::Tet4, index into tet)` for a linear element,
/// `(ElementKind::Tet10, index into tet10)` for a quadratic one, in mesher element order.
/// Empty for hex8 and tet4 meshes (identity numbering).
pub fn mixed_element_index(mesh: &mesh::Mesh) -> Vec<(ElementKind, u32)> {
    let mesh::Solids::Tet10(mixed) = &mesh.solids else {
        return Vec::new();
    };
    let (mut nl, mut nq) = (0u32, 0u32);
    mixed
        .midside
        .iter()
        .map(|m| match m {
            None => {
                nl += 1;
                (ElementKind::Tet4, nl - 1)
            }
            Some(_) => {
                nq += 1;
                (ElementKind::Tet10, nq - 1)
            }
        })
        .collect()
}

/// The quadratic-structure request `requested` (entries of
/// [`mesh::MeshOptions::quadratic`]: `"all"`, `"paper"` or structure keys) with the
/// structures whose material in `library` is a gas kept linear: `"all"` and `"paper"` are
/// expanded to the volume structures of `table` (all of them, or those of
/// [`mesh::PAPER_QUADRATIC_STRUCTURES`]) less the gas ones; an explicit key is kept as
/// asked. Returns the request to mesh with and the keys kept linear for being a gas. Why:
/// a gas has no shear stiffness, and a quadratic tetrahedron has few volume constraints
/// for its 30 freedoms (one with P2/P0, [`super::tet10`], which then has 29 zero-energy
/// modes; the corner values of a linear pressure, shared between elements, with P2/P1
/// and the composite element, [`super::tet10_composite`]), so a gas-filled region of them
/// is a mechanism (with P2/P0 the default head's frontal sinus inverts under the Nahum
/// impactor), whereas linear tetrahedra with a pressure at every node stay stable.
pub fn gas_free_quadratic(
    requested: &[String],
    table: &StructureTable,
    library: &MaterialLibrary,
) -> (Vec<String>, Vec<String>) {
    let is_gas = |key: &str| {
        matches!(
            library.material_for_structure(key),
            Ok((_, Material::Solid(Solid::IdealGas(_))))
        )
    };
    let (mut out, mut linear) = (Vec::new(), Vec::new());
    let mut push = |key: &str, out: &mut Vec<String>| {
        if is_gas(key) {
            if !linear.iter().any(|k: &String| k == key) {
                linear.push(key.to_string());
            }
        } else if !out.iter().any(|k: &String| k == key) {
            out.push(key.to_string());
        }
    };
    for r in requested {
        if r == mesh::QUADRATIC_ALL {
            for s in table.structures().iter().filter(|s| !s.is_membrane()) {
                push(&s.key, &mut out);
            }
        } else if r == mesh::QUADRATIC_PAPER {
            for k in mesh::PAPER_QUADRATIC_STRUCTURES {
                if table.by_key(k).is_some_and(|s| !s.is_membrane()) {
                    push(k, &mut out);
                }
            }
        } else if !out.contains(r) {
            out.push(r.clone());
        }
    }
    (out, linear)
}

/// The global solver index (hexahedra, tetrahedra, then quadratic tetrahedra, as
/// [`solver_structure`]) of every mesher element of `mesh`, in mesher order: the identity
/// for hex8 and tet4 meshes; for a mixed-order mesh, linear element k of the solver's `tet`
/// is k and quadratic element j of its `tet10` is (number of linear elements) + j
/// ([`mixed_element_index`]). Maps the mesher's element sets to solver elements.
pub fn solver_element_index(mesh: &mesh::Mesh) -> Vec<u32> {
    let idx = mixed_element_index(mesh);
    if idx.is_empty() {
        return (0..mesh.solids.len() as u32).collect();
    }
    let linear = idx.iter().filter(|(k, _)| *k == ElementKind::Tet4).count() as u32;
    idx.iter()
        .map(|&(kind, i)| {
            if kind == ElementKind::Tet4 {
                i
            } else {
                linear + i
            }
        })
        .collect()
}

/// One value per mesher element of a mixed-order mesh from the solver's per-tet4 and
/// per-tet10 values ([`mixed_element_index`]); errors when the counts differ. Empty value
/// slices (no mass scaling) give an empty result.
fn mixed_values(
    mesh: &mesh::Mesh,
    model: &Model,
    linear: &[f64],
    quadratic: &[f64],
) -> Result<Vec<f64>, SolverError> {
    let index = mixed_element_index(mesh);
    let nl = index
        .iter()
        .filter(|(k, _)| *k == ElementKind::Tet4)
        .count();
    if nl != model.mesh().tet.len() || index.len() - nl != model.mesh().tet10.len() {
        return Err(invalid(
            "mesh.solids (tet10)",
            format!(
                "{nl} linear and {} quadratic elements for a model of {} and {}",
                index.len() - nl,
                model.mesh().tet.len(),
                model.mesh().tet10.len()
            ),
        ));
    }
    Ok(index
        .iter()
        .map(|&(k, i)| {
            let v = if k == ElementKind::Tet4 {
                linear
            } else {
                quadratic
            };
            v.get(i as usize).copied().unwrap_or(0.0)
        })
        .collect())
}

/// Σ of one value per solid element over the elements of each structure key (hexahedra
/// of a hex8 mesh or tetrahedra of a tet4 mesh).
fn per_structure(
    mesh: &mesh::Mesh,
    table: &StructureTable,
    model: &Model,
    values: &[f64],
) -> Result<BTreeMap<String, f64>, SolverError> {
    let mut out = BTreeMap::new();
    let added = values;
    let other = match mesh.solids {
        mesh::Solids::Hex8(_) => model.mesh().tet.len() + model.mesh().tet10.len(),
        mesh::Solids::Tet4(_) => model.mesh().hex.len() + model.mesh().tet10.len(),
        mesh::Solids::Tet10(_) => model.mesh().hex.len(),
    };
    if mesh.structure.len() != added.len() || other != 0 {
        return Err(invalid(
            "mesh.structure",
            format!(
                "has {} entries for a model of {} hexahedra and {} tetrahedra",
                mesh.structure.len(),
                model.mesh().hex.len(),
                model.mesh().tet.len()
            ),
        ));
    }
    let mut by_id: [Option<&str>; 256] = [None; 256];
    for (e, (&sid, &dm)) in mesh.structure.iter().zip(added).enumerate() {
        let key = match by_id[sid as usize] {
            Some(k) => k,
            None => {
                let k = table.by_id(sid).map(|s| s.key.as_str()).ok_or_else(|| {
                    invalid(
                        format!("element {e}"),
                        format!("structure id {sid} is not in the structure table"),
                    )
                })?;
                by_id[sid as usize] = Some(k);
                k
            }
        };
        match out.get_mut(key) {
            Some(v) => *v += dm,
            None => {
                out.insert(key.to_string(), dm);
            }
        }
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::solver::{block, MassScaling};

    /// Two tetrahedra sharing a face: element 0 quadratic, element 1 linear, tied.
    fn mixed_mesh() -> mesh::Mesh {
        let x = vec![
            [0.0, 0.0, 0.0],
            [0.004, 0.0, 0.0],
            [0.0, 0.004, 0.0],
            [0.0, 0.0, 0.004],
            [0.004, 0.004, 0.004],
        ];
        let t = vec![[0, 1, 2, 3], [1, 4, 2, 3]];
        let m = block::tet4_to_mixed(&x, &t, |e| e == 0);
        let midside = vec![Some(std::array::from_fn(|i| m.tet10[0][4 + i])), None];
        mesh::Mesh {
            nodes: m.nodes,
            solids: mesh::Solids::Tet10(mesh::MixedTets {
                corners: t,
                midside,
            }),
            structure: vec![14, 14],
            compartment: None,
            material_axis: Vec::new(),
            shells: Vec::new(),
            element_sets: Vec::new(),
            shell_sets: Vec::new(),
            node_sets: Vec::new(),
            region_node_sets: Vec::new(),
            exterior: Vec::new(),
            interfaces: Vec::new(),
            midside_ties: m.ties,
        }
    }

    #[test]
    fn mixed_order_mesh_splits_into_tet4_and_tet10_with_ties() {
        let fe = mixed_mesh();
        let table = StructureTable::default_table();
        let lib = MaterialLibrary::default();
        let input = from_mesh(&fe, &lib, &table).unwrap();
        let m = &input.mesh;
        assert_eq!(m.tet, vec![[1, 4, 2, 3]]);
        assert_eq!(m.tet10.len(), 1);
        assert_eq!(&m.tet10[0][..4], &[0, 1, 2, 3]);
        assert_eq!(m.ties, fe.midside_ties);
        // The shared face 1-2-3 has 3 tied edges.
        assert_eq!(m.ties.len(), 3);
        assert_eq!(input.tet_points.len(), 1);
        assert_eq!(input.tet10_points.len(), 1);
        assert_eq!(
            mixed_element_index(&fe),
            vec![(ElementKind::Tet10, 0), (ElementKind::Tet4, 0)]
        );
        // The default library's air sinuses are a gas: kept linear in "paper" and "all",
        // kept as asked by key.
        let (paper, gas) = gas_free_quadratic(&["paper".into()], &table, &lib);
        assert_eq!(gas, vec!["frontal_sinus", "maxillary_sinus"]);
        assert_eq!(paper.len(), mesh::PAPER_QUADRATIC_STRUCTURES.len() - 2);
        let (all, gas_all) = gas_free_quadratic(&["all".into(), "csf".into()], &table, &lib);
        assert_eq!(gas_all, gas);
        assert!(all.contains(&"skin".to_string()) && !all.contains(&"frontal_sinus".into()));
        assert_eq!(all.iter().filter(|k| *k == "csf").count(), 1);
        let (keyed, none) = gas_free_quadratic(&["frontal_sinus".into()], &table, &lib);
        assert_eq!((keyed, none.len()), (vec!["frontal_sinus".to_string()], 0));
        // Mesher element 0 (quadratic) is solver element 1, after the one linear element;
        // the corners of each solver element are those of its mesher element.
        assert_eq!(solver_element_index(&fe), vec![1, 0]);
        for (e, &g) in solver_element_index(&fe).iter().enumerate() {
            assert_eq!(m.solid_corners(g as usize), &fe.solids.nodes(e)[..4]);
        }
        assert_eq!(input.summary.structures["cerebrum_white_matter"], 2);
        let config = SolverConfig {
            mass_scaling: Some(MassScaling::to_target(1e-5)),
            ..SolverConfig::default()
        };
        let (model, state) = input.into_model(config).unwrap();
        assert_eq!(state.tet10_points.len(), 1);
        let added = added_mass_per_structure(&fe, &table, &model).unwrap();
        let total = model.mass_scaling().unwrap().added_mass;
        assert!(total > 0.0);
        assert!((added["cerebrum_white_matter"] / total - 1.0).abs() < 1e-12);
        let scratch = model.scratch();
        let hg = hourglass_per_structure(&fe, &table, &model, &scratch).unwrap();
        assert_eq!(hg["cerebrum_white_matter"], 0.0);
    }
}
