//! STL import, validation, placement and voxelisation (paper §2.1.3: helmets, probes and CAD
//! parts enter the label volume this way).
//!
//! Pipeline: [`read_stl`] (ASCII or binary, vertices welded) → [`TriMesh::check_closed`] →
//! [`TriMesh::transformed`] by a [`Transform`] (STL length unit → metres, scale, rotation,
//! translation) → [`voxelise`] on a [`Volume`]'s grid → [`paint_mesh`] into a label volume.
//!
//! # Voxelisation
//!
//! [`VoxeliseMethod::RayParity`] (the default, used by [`voxelise`] and [`paint_mesh`]) is
//! exact for closed meshes: the mesh is mapped into the grid's continuous voxel-index space
//! (`q = A⁻¹·p`; inside-ness is invariant under the affine map), its coordinates are
//! snapped to a fixed-point lattice of 2⁻²⁴ voxel (≈ 6·10⁻¹¹ m at 1 mm), and each row of voxel centres
//! `{(x, j, k)}` is a ray along +i. Whether the row point `(j, k)` lies inside a projected
//! triangle is decided with exact integer (`i128`) orientation tests and the symbolic
//! perturbation `(j, k) → (j + ε, k + ε²)`, so rays through projected edges or vertices are
//! counted exactly once and the crossing parity is right for every row. All crossings of a
//! row are collected once, sorted, and the voxels between crossings `2r` and `2r + 1` are
//! filled: voxel `i` is inside iff an odd number of crossings lie at `x < i`. Voxel centres
//! exactly on the surface are thus resolved as if displaced by `(−δ, +ε, +ε²)` voxel; e.g. a
//! 10 mm cube with faces on voxel-centre planes of a 1 mm grid gets exactly 1000 voxels.
//! The cost is
//! linear in voxels plus the sum over triangles of the rows their projections cover.
//!
//! [`VoxeliseMethod::WindingNumber`] computes the generalised winding number
//! `w(p) = Σ_t Ω_t(p) / 4π` (Ω_t: signed solid angle of triangle t seen from p, by the
//! Van Oosterom–Strackee formula) at each voxel centre in the mesh's bounding box and marks
//! `|w| ≥ ½`. It accepts open or defective meshes, but costs O(voxels × triangles): use it
//! on small grids or as a check.

use std::collections::HashMap;
use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::Path;

use nalgebra::{Matrix3, Rotation3, Unit, Vector3};

use super::volume::{LabelVolume, Mask, Volume};
use super::ImageError;

/// A triangle surface: vertex positions and triangles as indices into `vertices`.
///
/// Coordinates are in whatever unit the source used until a [`Transform`] maps them to
/// metres (the world frame of the grids).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct TriMesh {
    /// Vertex positions.
    pub vertices: Vec<[f64; 3]>,
    /// Triangles, three vertex indices each (counter-clockwise seen from outside, for
    /// well-formed STL; orientation is not needed by the voxelisers).
    pub triangles: Vec<[u32; 3]>,
}

/// What is wrong with a mesh (see [`TriMesh::check_closed`]).
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum MeshError {
    /// No triangles.
    #[error("mesh has no triangles")]
    Empty,
    /// A triangle refers to a vertex that does not exist.
    #[error(
        "triangle {triangle} refers to vertex {index}, but there are only {n_vertices} vertices"
    )]
    BadIndex {
        /// The triangle.
        triangle: usize,
        /// The offending index.
        index: u32,
        /// Number of vertices.
        n_vertices: usize,
    },
    /// A vertex coordinate is NaN or infinite.
    #[error("vertex {vertex} has a non-finite coordinate {coords:?}")]
    NonFinite {
        /// The vertex.
        vertex: usize,
        /// Its coordinates.
        coords: [f64; 3],
    },
    /// Zero-area triangles (see [`TriMesh::drop_degenerate`]).
    #[error("{count} degenerate (zero-area) triangles, the first is triangle {first}; TriMesh::drop_degenerate removes them")]
    Degenerate {
        /// How many.
        count: usize,
        /// Index of the first one.
        first: usize,
    },
    /// Edges not shared by exactly two triangles: the surface does not enclose a volume.
    #[error("surface is not closed: {boundary_edges} boundary edges (used by one triangle) and {non_manifold_edges} non-manifold edges (used by more than two), e.g. the edge {example:?}; holes are not filled, repair the STL")]
    NotClosed {
        /// Edges used by exactly one triangle.
        boundary_edges: usize,
        /// Edges used by three or more triangles.
        non_manifold_edges: usize,
        /// End points of one offending edge.
        example: [[f64; 3]; 2],
    },
}

/// Relative area threshold below which a triangle counts as degenerate:
/// `|(b − a) × (c − a)| ≤ DEGENERATE_REL · L²`, `L` the longest edge.
const DEGENERATE_REL: f64 = 1e-12;

impl TriMesh {
    /// Number of triangles.
    pub fn len(&self) -> usize {
        self.triangles.len()
    }

    /// Whether the mesh has no triangles.
    pub fn is_empty(&self) -> bool {
        self.triangles.is_empty()
    }

    fn tri(&self, t: &[u32; 3]) -> [[f64; 3]; 3] {
        [
            self.vertices[t[0] as usize],
            self.vertices[t[1] as usize],
            self.vertices[t[2] as usize],
        ]
    }

    fn check_indices(&self) -> Result<(), MeshError> {
        let n = self.vertices.len();
        for (ti, t) in self.triangles.iter().enumerate() {
            if let Some(&index) = t.iter().find(|&&v| v as usize >= n) {
                return Err(MeshError::BadIndex {
                    triangle: ti,
                    index,
                    n_vertices: n,
                });
            }
        }
        Ok(())
    }

    fn is_degenerate(&self, t: &[u32; 3]) -> bool {
        if t[0] == t[1] || t[1] == t[2] || t[0] == t[2] {
            return true;
        }
        let [a, b, c] = self.tri(t);
        let (a, b, c) = (Vector3::from(a), Vector3::from(b), Vector3::from(c));
        let l2 = (b - a)
            .norm_squared()
            .max((c - b).norm_squared())
            .max((a - c).norm_squared());
        (b - a).cross(&(c - a)).norm() <= DEGENERATE_REL * l2
    }

    /// Check that the mesh is a closed surface the voxeliser can fill.
    ///
    /// In order: at least one triangle; all indices valid; all coordinates finite; no
    /// degenerate triangles (repeated vertex, or `|(b − a) × (c − a)| ≤ 10⁻¹²·L²`); every
    /// undirected edge used by exactly two triangles. The last check is what "closed" means
    /// here (a watertight 2-manifold edge graph); orientation consistency is not required.
    pub fn check_closed(&self) -> Result<(), MeshError> {
        if self.triangles.is_empty() {
            return Err(MeshError::Empty);
        }
        self.check_indices()?;
        if let Some((vertex, &coords)) = self
            .vertices
            .iter()
            .enumerate()
            .find(|(_, p)| !p.iter().all(|c| c.is_finite()))
        {
            return Err(MeshError::NonFinite { vertex, coords });
        }
        let degenerate: Vec<usize> = (0..self.triangles.len())
            .filter(|&i| self.is_degenerate(&self.triangles[i]))
            .collect();
        if let Some(&first) = degenerate.first() {
            return Err(MeshError::Degenerate {
                count: degenerate.len(),
                first,
            });
        }
        let mut edges: Vec<(u32, u32)> = Vec::with_capacity(3 * self.triangles.len());
        for t in &self.triangles {
            for e in 0..3 {
                let (u, v) = (t[e], t[(e + 1) % 3]);
                edges.push((u.min(v), u.max(v)));
            }
        }
        edges.sort_unstable();
        let (mut boundary, mut non_manifold, mut example) = (0usize, 0usize, None);
        let mut s = 0;
        while s < edges.len() {
            let mut e = s + 1;
            while e < edges.len() && edges[e] == edges[s] {
                e += 1;
            }
            match e - s {
                2 => {}
                1 => boundary += 1,
                _ => non_manifold += 1,
            }
            if e - s != 2 && example.is_none() {
                example = Some(edges[s]);
            }
            s = e;
        }
        match example {
            None => Ok(()),
            Some((u, v)) => Err(MeshError::NotClosed {
                boundary_edges: boundary,
                non_manifold_edges: non_manifold,
                example: [self.vertices[u as usize], self.vertices[v as usize]],
            }),
        }
    }

    /// Repair option: remove degenerate (zero-area, as in [`check_closed`](Self::check_closed))
    /// triangles and return how many were removed. Holes are never filled: if removing them
    /// opens the surface, `check_closed` reports it. Triangles with invalid indices are kept
    /// (they are reported by `check_closed`).
    pub fn drop_degenerate(&mut self) -> usize {
        let n = self.vertices.len();
        let before = self.triangles.len();
        let keep: Vec<[u32; 3]> = self
            .triangles
            .iter()
            .filter(|t| t.iter().any(|&v| v as usize >= n) || !self.is_degenerate(t))
            .copied()
            .collect();
        self.triangles = keep;
        before - self.triangles.len()
    }

    /// Axis-aligned bounding box `(min, max)` of the vertices used by triangles; `None` if
    /// there are no triangles.
    pub fn bounding_box(&self) -> Option<([f64; 3], [f64; 3])> {
        let mut lo = [f64::INFINITY; 3];
        let mut hi = [f64::NEG_INFINITY; 3];
        for t in &self.triangles {
            for &v in t {
                let p = self.vertices.get(v as usize)?;
                for d in 0..3 {
                    lo[d] = lo[d].min(p[d]);
                    hi[d] = hi[d].max(p[d]);
                }
            }
        }
        if self.triangles.is_empty() {
            None
        } else {
            Some((lo, hi))
        }
    }

    /// Signed enclosed volume `V = Σ_t a · (b × c) / 6` (unit³; positive for outward
    /// counter-clockwise triangles of a closed mesh). Invalid indices contribute nothing.
    pub fn signed_volume(&self) -> f64 {
        let n = self.vertices.len();
        self.triangles
            .iter()
            .filter(|t| t.iter().all(|&v| (v as usize) < n))
            .map(|t| {
                let [a, b, c] = self.tri(t);
                Vector3::from(a).dot(&Vector3::from(b).cross(&Vector3::from(c))) / 6.0
            })
            .sum()
    }

    /// The generalised winding number `w(p) = Σ_t Ω_t(p) / 4π` at `p`, with the signed solid
    /// angle `tan(Ω/2) = a·(b×c) / (|a||b||c| + (a·b)|c| + (a·c)|b| + (b·c)|a|)`
    /// (Van Oosterom & Strackee 1983; `a, b, c` the vertices relative to `p`).
    /// For a closed, outward-oriented surface it is 1 inside and 0 outside.
    pub fn winding_number(&self, p: [f64; 3]) -> f64 {
        let p = Vector3::from(p);
        let n = self.vertices.len();
        let mut sum = 0.0;
        for t in &self.triangles {
            if t.iter().any(|&v| v as usize >= n) {
                continue;
            }
            let [a, b, c] = self.tri(t);
            let a = Vector3::from(a) - p;
            let b = Vector3::from(b) - p;
            let c = Vector3::from(c) - p;
            let (la, lb, lc) = (a.norm(), b.norm(), c.norm());
            let num = a.dot(&b.cross(&c));
            let den = la * lb * lc + a.dot(&b) * lc + a.dot(&c) * lb + b.dot(&c) * la;
            sum += 2.0 * num.atan2(den);
        }
        sum / (4.0 * std::f64::consts::PI)
    }

    /// The mesh with every vertex mapped by `t` (see [`Transform::apply`]); fails if the
    /// transform is invalid.
    pub fn transformed(&self, t: &Transform) -> Result<TriMesh, ImageError> {
        t.validate()?;
        Ok(TriMesh {
            vertices: self.vertices.iter().map(|&p| t.apply(p)).collect(),
            triangles: self.triangles.clone(),
        })
    }
}

/// Length unit of an STL file's coordinates.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
pub enum StlUnits {
    /// Metres (factor 1).
    #[default]
    Metre,
    /// Millimetres (10⁻³ m), the usual CAD unit.
    Millimetre,
    /// Centimetres (10⁻² m).
    Centimetre,
    /// Micrometres (10⁻⁶ m).
    Micrometre,
    /// Inches (0.0254 m).
    Inch,
}

impl StlUnits {
    /// Metres per unit.
    pub fn to_metres(self) -> f64 {
        match self {
            Self::Metre => 1.0,
            Self::Millimetre => 1e-3,
            Self::Centimetre => 1e-2,
            Self::Micrometre => 1e-6,
            Self::Inch => 0.0254,
        }
    }
}

/// Placement of an STL part in the world frame:
/// `p′ = R · (S · (u · p)) + t`, with `u` the unit factor ([`StlUnits::to_metres`]),
/// `S = diag(scale)` (dimensionless), `R` a rotation (orthogonal, det +1) and `t` in metres.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Transform {
    /// Length unit of the input coordinates.
    pub units: StlUnits,
    /// Per-axis scale factors (dimensionless, applied after the unit conversion).
    pub scale: [f64; 3],
    /// Rotation matrix.
    pub rotation: Matrix3<f64>,
    /// Translation, metres.
    pub translation: [f64; 3],
}

impl Default for Transform {
    fn default() -> Self {
        Self::identity(StlUnits::Metre)
    }
}

impl Transform {
    /// No scaling, rotation or translation; coordinates in `units`.
    pub fn identity(units: StlUnits) -> Self {
        Self {
            units,
            scale: [1.0; 3],
            rotation: Matrix3::identity(),
            translation: [0.0; 3],
        }
    }

    /// Set a uniform scale factor.
    pub fn with_uniform_scale(mut self, s: f64) -> Self {
        self.scale = [s; 3];
        self
    }

    /// Set per-axis scale factors.
    pub fn with_scale(mut self, s: [f64; 3]) -> Self {
        self.scale = s;
        self
    }

    /// Set the rotation matrix (checked by [`validate`](Self::validate)).
    pub fn with_rotation_matrix(mut self, r: Matrix3<f64>) -> Self {
        self.rotation = r;
        self
    }

    /// Set the rotation to `degrees` (right-handed) about `axis` (any non-zero length).
    /// A zero or non-finite axis gives a non-finite matrix that `validate` rejects.
    pub fn with_axis_angle_deg(mut self, axis: [f64; 3], degrees: f64) -> Self {
        let a = Vector3::from(axis);
        let n = a.norm();
        self.rotation = if n > 0.0 && n.is_finite() {
            *Rotation3::from_axis_angle(&Unit::new_unchecked(a / n), degrees.to_radians()).matrix()
        } else {
            Matrix3::from_element(f64::NAN)
        };
        self
    }

    /// Set the rotation from Euler angles in degrees about the fixed x, then y, then z axes:
    /// `R = R_z(γ) · R_y(β) · R_x(α)` for `[α, β, γ]`.
    pub fn with_euler_xyz_deg(mut self, angles: [f64; 3]) -> Self {
        let r = |axis: Vector3<f64>, deg: f64| {
            *Rotation3::from_axis_angle(&Unit::new_unchecked(axis), deg.to_radians()).matrix()
        };
        self.rotation =
            r(Vector3::z(), angles[2]) * r(Vector3::y(), angles[1]) * r(Vector3::x(), angles[0]);
        self
    }

    /// Set the translation, metres.
    pub fn with_translation(mut self, t: [f64; 3]) -> Self {
        self.translation = t;
        self
    }

    /// Check: scale factors finite and non-zero, translation finite, rotation finite with
    /// `‖RᵀR − I‖_max ≤ 10⁻⁹` and `det R > 0`.
    pub fn validate(&self) -> Result<(), ImageError> {
        let bad = |name: &str, reason: String| ImageError::InvalidArgument {
            name: format!("transform {name}"),
            reason,
        };
        if !self.scale.iter().all(|s| s.is_finite() && *s != 0.0) {
            return Err(bad(
                "scale",
                format!("{:?} must be finite and non-zero", self.scale),
            ));
        }
        if !self.translation.iter().all(|s| s.is_finite()) {
            return Err(bad(
                "translation",
                format!("{:?} m is not finite", self.translation),
            ));
        }
        let r = &self.rotation;
        if !r.iter().all(|v| v.is_finite()) {
            return Err(bad(
                "rotation",
                "has a non-finite entry (zero axis?)".into(),
            ));
        }
        let err = (r.transpose() * r - Matrix3::identity()).abs().max();
        if err > 1e-9 || r.determinant() <= 0.0 {
            return Err(bad(
                "rotation",
                format!(
                    "is not a proper rotation (‖RᵀR − I‖ = {err:e}, det = {})",
                    r.determinant()
                ),
            ));
        }
        Ok(())
    }

    /// `p′ = R · (S · (u · p)) + t`, metres.
    pub fn apply(&self, p: [f64; 3]) -> [f64; 3] {
        let u = self.units.to_metres();
        let s = Vector3::new(
            u * self.scale[0] * p[0],
            u * self.scale[1] * p[1],
            u * self.scale[2] * p[2],
        );
        let q = self.rotation * s;
        [
            q[0] + self.translation[0],
            q[1] + self.translation[1],
            q[2] + self.translation[2],
        ]
    }
}

// ---------------------------------------------------------------------------------------
// STL files
// ---------------------------------------------------------------------------------------

fn stl_err(path: &Path, reason: impl Into<String>) -> ImageError {
    ImageError::Stl {
        path: path.to_path_buf(),
        reason: reason.into(),
    }
}

/// Welds vertices with bit-equal coordinates (−0.0 counted as +0.0).
#[derive(Default)]
struct Welder {
    map: HashMap<[u64; 3], u32>,
    mesh: TriMesh,
}

impl Welder {
    fn vertex(&mut self, p: [f64; 3]) -> u32 {
        let p = p.map(|c| if c == 0.0 { 0.0 } else { c });
        let key = p.map(f64::to_bits);
        let next = self.mesh.vertices.len() as u32;
        *self.map.entry(key).or_insert_with(|| {
            self.mesh.vertices.push(p);
            next
        })
    }

    fn triangle(&mut self, t: [[f64; 3]; 3]) {
        let tri = t.map(|p| self.vertex(p));
        self.mesh.triangles.push(tri);
    }
}

/// Read an ASCII or binary STL file, welding vertices with bit-equal coordinates so that
/// the triangles share vertices (connectivity for [`TriMesh::check_closed`]).
///
/// A file is binary iff it has at least 84 bytes and `84 + 50·n` equals its size, `n` the
/// little-endian `u32` at byte 80 — so binary files whose 80-byte header starts with
/// "solid" are recognised. Otherwise a file starting with "solid" is parsed as ASCII.
/// Errors (never panics): missing file, empty file, truncated binary, malformed ASCII
/// (with line number), non-finite coordinates, no triangles. Facet normals are ignored.
pub fn read_stl(path: impl AsRef<Path>) -> Result<TriMesh, ImageError> {
    let path = path.as_ref();
    let bytes = std::fs::read(path).map_err(|e| ImageError::Io {
        path: path.to_path_buf(),
        source: e,
    })?;
    if bytes.is_empty() {
        return Err(stl_err(path, "file is empty"));
    }
    let binary_n = if bytes.len() >= 84 {
        let n = u32::from_le_bytes([bytes[80], bytes[81], bytes[82], bytes[83]]) as u64;
        (84 + 50 * n == bytes.len() as u64).then_some(n as usize)
    } else {
        None
    };
    let looks_ascii = {
        let start = bytes
            .iter()
            .position(|b| !b.is_ascii_whitespace())
            .unwrap_or(0);
        bytes[start..].starts_with(b"solid")
    };
    let mesh = match binary_n {
        Some(n) => parse_binary(path, &bytes, n)?,
        None if looks_ascii => parse_ascii(path, &bytes)?,
        None if bytes.len() < 84 => {
            return Err(stl_err(
                path,
                format!(
                    "{} bytes: too short for a binary STL (84-byte header) and not ASCII (no \"solid\")",
                    bytes.len()
                ),
            ))
        }
        None => {
            let n = u32::from_le_bytes([bytes[80], bytes[81], bytes[82], bytes[83]]) as u64;
            return Err(stl_err(
                path,
                format!(
                    "truncated or corrupt binary STL: the header announces {n} triangles ({} bytes) but the file has {} bytes",
                    84 + 50 * n,
                    bytes.len()
                ),
            ));
        }
    };
    if mesh.triangles.is_empty() {
        return Err(stl_err(path, "contains no triangles"));
    }
    Ok(mesh)
}

fn check_finite(path: &Path, facet: usize, t: &[[f64; 3]; 3]) -> Result<(), ImageError> {
    if t.iter().flatten().all(|c| c.is_finite()) {
        Ok(())
    } else {
        Err(stl_err(
            path,
            format!("facet {facet} has a non-finite vertex coordinate: {t:?}"),
        ))
    }
}

fn parse_binary(path: &Path, bytes: &[u8], n: usize) -> Result<TriMesh, ImageError> {
    let mut w = Welder::default();
    w.mesh.triangles.reserve(n);
    for (f, rec) in bytes[84..].chunks_exact(50).enumerate() {
        let mut t = [[0.0f64; 3]; 3];
        for (v, tv) in t.iter_mut().enumerate() {
            for (c, tc) in tv.iter_mut().enumerate() {
                let o = 12 + 12 * v + 4 * c;
                *tc = f32::from_le_bytes([rec[o], rec[o + 1], rec[o + 2], rec[o + 3]]) as f64;
            }
        }
        check_finite(path, f, &t)?;
        w.triangle(t);
    }
    Ok(w.mesh)
}

fn parse_ascii(path: &Path, bytes: &[u8]) -> Result<TriMesh, ImageError> {
    let text = std::str::from_utf8(bytes).map_err(|e| {
        stl_err(
            path,
            format!(
                "starts with \"solid\" but is not valid ASCII text ({e}); a binary STL whose \
             header starts with \"solid\" and whose size is not 84 + 50·n is truncated or corrupt"
            ),
        )
    })?;
    let mut w = Welder::default();
    let mut loop_verts: Option<Vec<[f64; 3]>> = None;
    let mut in_facet = false;
    let mut facet = 0usize;
    for (ln, line) in text.lines().enumerate() {
        let lineno = ln + 1;
        let mut tok = line.split_whitespace();
        let Some(kw) = tok.next() else { continue };
        let bad = |what: &str| stl_err(path, format!("line {lineno}: {what}: {:?}", line.trim()));
        match kw {
            "solid" | "endsolid" => {
                if in_facet {
                    return Err(bad("solid/endsolid inside a facet"));
                }
            }
            "facet" => {
                if in_facet {
                    return Err(bad("facet inside a facet"));
                }
                in_facet = true;
            }
            "outer" => {
                if !in_facet || loop_verts.is_some() {
                    return Err(bad("'outer loop' outside a facet"));
                }
                loop_verts = Some(Vec::with_capacity(3));
            }
            "vertex" => {
                let Some(vs) = loop_verts.as_mut() else {
                    return Err(bad("vertex outside 'outer loop'"));
                };
                let mut p = [0.0; 3];
                for c in &mut p {
                    *c = tok
                        .next()
                        .and_then(|s| s.parse::<f64>().ok())
                        .ok_or_else(|| bad("vertex needs three numbers"))?;
                }
                if tok.next().is_some() {
                    return Err(bad("vertex has more than three numbers"));
                }
                vs.push(p);
            }
            "endloop" => {
                let Some(vs) = loop_verts.take() else {
                    return Err(bad("endloop without 'outer loop'"));
                };
                if vs.len() != 3 {
                    return Err(bad(&format!(
                        "loop has {} vertices (STL facets are triangles)",
                        vs.len()
                    )));
                }
                let t = [vs[0], vs[1], vs[2]];
                check_finite(path, facet, &t)?;
                w.triangle(t);
                facet += 1;
            }
            "endfacet" => {
                if !in_facet || loop_verts.is_some() {
                    return Err(bad("endfacet without a complete facet"));
                }
                in_facet = false;
            }
            _ => return Err(bad("unknown keyword")),
        }
    }
    if in_facet || loop_verts.is_some() {
        return Err(stl_err(path, "ASCII STL ends inside a facet (truncated?)"));
    }
    Ok(w.mesh)
}

/// Write a binary STL (80-byte header "HeadModel binary STL", little-endian `u32` count,
/// then per triangle: unit normal `(b − a) × (c − a)` normalised (zero if degenerate),
/// three vertices, 2-byte attribute 0; all as `f32`, so coordinates are rounded to `f32`).
pub fn write_stl_binary(path: impl AsRef<Path>, mesh: &TriMesh) -> Result<(), ImageError> {
    let path = path.as_ref();
    mesh.check_indices()
        .map_err(|e| stl_err(path, format!("cannot write: {e}")))?;
    let n = u32::try_from(mesh.triangles.len())
        .map_err(|_| stl_err(path, "more than 2³² triangles"))?;
    if let Some((v, p)) = mesh
        .vertices
        .iter()
        .enumerate()
        .find(|(_, p)| !p.iter().all(|c| c.is_finite()))
    {
        return Err(stl_err(
            path,
            format!("cannot write: vertex {v} has a non-finite coordinate {p:?}"),
        ));
    }
    let io = |e| ImageError::Io {
        path: path.to_path_buf(),
        source: e,
    };
    let mut w = BufWriter::new(File::create(path).map_err(io)?);
    let mut header = [b' '; 80];
    header[..20].copy_from_slice(b"HeadModel binary STL");
    let mut write = || -> std::io::Result<()> {
        w.write_all(&header)?;
        w.write_all(&n.to_le_bytes())?;
        for t in &mesh.triangles {
            let [a, b, c] = mesh.tri(t);
            let nrm =
                (Vector3::from(b) - Vector3::from(a)).cross(&(Vector3::from(c) - Vector3::from(a)));
            let len = nrm.norm();
            let nrm = if len > 0.0 {
                nrm / len
            } else {
                Vector3::zeros()
            };
            for x in nrm.iter() {
                w.write_all(&(*x as f32).to_le_bytes())?;
            }
            for p in [a, b, c] {
                for x in p {
                    w.write_all(&(x as f32).to_le_bytes())?;
                }
            }
            w.write_all(&[0, 0])?;
        }
        w.flush()
    };
    write().map_err(io)
}

// ---------------------------------------------------------------------------------------
// Voxelisation
// ---------------------------------------------------------------------------------------

/// Which inside test [`voxelise_with`] uses (see the module docs).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
pub enum VoxeliseMethod {
    /// Exact ray parity along +i per row; requires a closed mesh (checked). Fast.
    #[default]
    RayParity,
    /// Generalised winding number `|w| ≥ ½`; accepts open meshes; O(voxels × triangles).
    WindingNumber,
}

/// Fixed-point scale of the snapped `(j, k)` coordinates: 2²⁴ per voxel.
const FIX_SCALE: f64 = (1u64 << 24) as f64;
/// Largest |voxel coordinate| the fixed-point snapping accepts (2³⁶ voxels).
const FIX_LIMIT: f64 = (1u64 << 36) as f64;

/// Voxelise a closed mesh (world metres) on `grid`'s grid with [`VoxeliseMethod::RayParity`]:
/// a mask that is true at voxels whose centre lies inside the surface.
pub fn voxelise<T>(mesh: &TriMesh, grid: &Volume<T>) -> Result<Mask, ImageError> {
    voxelise_with(mesh, grid, VoxeliseMethod::RayParity)
}

fn mesh_err(e: MeshError) -> ImageError {
    stl_err(Path::new("<mesh>"), e.to_string())
}

/// [`voxelise`] with an explicit inside test.
pub fn voxelise_with<T>(
    mesh: &TriMesh,
    grid: &Volume<T>,
    method: VoxeliseMethod,
) -> Result<Mask, ImageError> {
    match method {
        VoxeliseMethod::RayParity => {
            mesh.check_closed().map_err(mesh_err)?;
            ray_parity(mesh, grid)
        }
        VoxeliseMethod::WindingNumber => {
            if mesh.triangles.is_empty() {
                return Err(mesh_err(MeshError::Empty));
            }
            mesh.check_indices().map_err(mesh_err)?;
            if let Some((vertex, &coords)) = mesh
                .vertices
                .iter()
                .enumerate()
                .find(|(_, p)| !p.iter().all(|c| c.is_finite()))
            {
                return Err(mesh_err(MeshError::NonFinite { vertex, coords }));
            }
            winding(mesh, grid)
        }
    }
}

/// Mesh vertices in continuous voxel-index coordinates of `grid`.
fn to_index_space<T>(mesh: &TriMesh, grid: &Volume<T>) -> Vec<[f64; 3]> {
    let inv = grid
        .affine()
        .try_inverse()
        .expect("Volume affines are checked invertible at construction");
    mesh.vertices
        .iter()
        .map(|p| {
            let v = inv * nalgebra::Vector4::new(p[0], p[1], p[2], 1.0);
            [v[0], v[1], v[2]]
        })
        .collect()
}

/// Index range `[ceil(lo), floor(hi)] ∩ [0, n − 1]`, or `None` if empty.
fn index_range(lo: f64, hi: f64, n: usize) -> Option<(usize, usize)> {
    let a = lo.ceil().max(0.0);
    let b = hi.floor().min(n as f64 - 1.0);
    (a <= b).then_some((a as usize, b as usize))
}

/// Exact 2-D orientation `(b − a) × (p − a)` on fixed-point coordinates.
#[inline]
fn orient(a: [i64; 2], b: [i64; 2], p: [i64; 2]) -> i128 {
    (b[0] - a[0]) as i128 * (p[1] - a[1]) as i128 - (b[1] - a[1]) as i128 * (p[0] - a[0]) as i128
}

/// Sign of `orient(a, b, p + (ε, ε²))` for infinitesimal ε > 0 (never 0 unless `a = b`).
#[inline]
fn orient_sos(a: [i64; 2], b: [i64; 2], p: [i64; 2]) -> (i128, i8) {
    let f = orient(a, b, p);
    let s = if f != 0 {
        f.signum() as i8
    } else if b[1] != a[1] {
        (a[1] - b[1]).signum() as i8
    } else {
        (b[0] - a[0]).signum() as i8
    };
    (f, s)
}

fn ray_parity<T>(mesh: &TriMesh, grid: &Volume<T>) -> Result<Mask, ImageError> {
    let [nx, ny, nz] = grid.dims();
    let mut mask = Volume::new(grid.dims(), *grid.affine(), false)?;
    let q = to_index_space(mesh, grid);
    if let Some(p) = q.iter().find(|p| !p.iter().all(|c| c.abs() < FIX_LIMIT)) {
        return Err(stl_err(
            Path::new("<mesh>"),
            format!("a vertex lies {p:?} voxels from the grid origin, beyond the 2³⁶ the voxeliser handles"),
        ));
    }
    let fix: Vec<[i64; 2]> = q
        .iter()
        .map(|p| {
            [
                (p[1] * FIX_SCALE).round() as i64,
                (p[2] * FIX_SCALE).round() as i64,
            ]
        })
        .collect();
    // x snapped to the same lattice, so that faces on voxel-centre planes are exact.
    let xs: Vec<f64> = q
        .iter()
        .map(|p| (p[0] * FIX_SCALE).round() / FIX_SCALE)
        .collect();
    let unit = 1i64 << 24;

    // (row = j + ny·k, x) of every crossing.
    let mut hits: Vec<(usize, f64)> = Vec::new();
    for t in &mesh.triangles {
        let [ia, ib, ic] = t.map(|v| v as usize);
        let (a, b, c) = (fix[ia], fix[ib], fix[ic]);
        let area = orient(a, b, c);
        if area == 0 {
            continue; // parallel to the rays: never crossed by a perturbed ray
        }
        let s = area.signum() as i8;
        let lo = |d: usize| a[d].min(b[d]).min(c[d]) as f64 / FIX_SCALE;
        let hi = |d: usize| a[d].max(b[d]).max(c[d]) as f64 / FIX_SCALE;
        let (Some((j0, j1)), Some((k0, k1))) =
            (index_range(lo(0), hi(0), ny), index_range(lo(1), hi(1), nz))
        else {
            continue;
        };
        let areaf = area as f64;
        for k in k0..=k1 {
            for j in j0..=j1 {
                let p = [j as i64 * unit, k as i64 * unit];
                let (wc, sc) = orient_sos(a, b, p);
                if sc != s {
                    continue;
                }
                let (_, sa) = orient_sos(b, c, p);
                if sa != s {
                    continue;
                }
                let (wb, sb) = orient_sos(c, a, p);
                if sb != s {
                    continue;
                }
                // Barycentric x, written so that equal vertex x's give that x exactly.
                let x = xs[ia]
                    + (wb as f64 * (xs[ib] - xs[ia]) + wc as f64 * (xs[ic] - xs[ia])) / areaf;
                hits.push((j + ny * k, x));
            }
        }
    }
    hits.sort_unstable_by(|u, v| u.0.cmp(&v.0).then(u.1.total_cmp(&v.1)));

    let data = mask.data_mut();
    let mut s = 0;
    while s < hits.len() {
        let row = hits[s].0;
        let mut e = s;
        while e < hits.len() && hits[e].0 == row {
            e += 1;
        }
        if (e - s) % 2 != 0 {
            return Err(stl_err(
                Path::new("<mesh>"),
                format!(
                    "voxel row {row} is crossed {} times (odd) although the mesh passed the closed check \
                     (an internal error of the exact ray test; please report it)",
                    e - s
                ),
            ));
        }
        let base = row * nx;
        for pair in hits[s..e].chunks_exact(2) {
            // Inside: x_in < i ≤ x_out.
            let first = (pair[0].1.floor() + 1.0).max(0.0);
            let last = pair[1].1.floor().min(nx as f64 - 1.0);
            if first <= last {
                for v in &mut data[base + first as usize..=base + last as usize] {
                    *v = true;
                }
            }
        }
        s = e;
    }
    Ok(mask)
}

fn winding<T>(mesh: &TriMesh, grid: &Volume<T>) -> Result<Mask, ImageError> {
    let [nx, ny, nz] = grid.dims();
    let mut mask = Volume::new(grid.dims(), *grid.affine(), false)?;
    let q = to_index_space(mesh, grid);
    let mut lo = [f64::INFINITY; 3];
    let mut hi = [f64::NEG_INFINITY; 3];
    for t in &mesh.triangles {
        for &v in t {
            for d in 0..3 {
                lo[d] = lo[d].min(q[v as usize][d]);
                hi[d] = hi[d].max(q[v as usize][d]);
            }
        }
    }
    let (Some((i0, i1)), Some((j0, j1)), Some((k0, k1))) = (
        index_range(lo[0], hi[0], nx),
        index_range(lo[1], hi[1], ny),
        index_range(lo[2], hi[2], nz),
    ) else {
        return Ok(mask);
    };
    for k in k0..=k1 {
        for j in j0..=j1 {
            for i in i0..=i1 {
                let p = grid.voxel_to_world([i as f64, j as f64, k as f64]);
                if mesh.winding_number(p).abs() >= 0.5 {
                    mask.set(i, j, k, true);
                }
            }
        }
    }
    Ok(mask)
}

// ---------------------------------------------------------------------------------------
// Painting
// ---------------------------------------------------------------------------------------

/// Which existing labels a painted structure may overwrite.
#[derive(Clone, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub enum OverwriteRule {
    /// Any label.
    All,
    /// Only background (label 0).
    BackgroundOnly,
    /// Only the listed labels.
    Only(Vec<u8>),
    /// Any label except the listed ones.
    AllExcept(Vec<u8>),
}

impl OverwriteRule {
    /// Whether a voxel currently labelled `current` may be overwritten.
    pub fn allows(&self, current: u8) -> bool {
        match self {
            Self::All => true,
            Self::BackgroundOnly => current == 0,
            Self::Only(l) => l.contains(&current),
            Self::AllExcept(l) => !l.contains(&current),
        }
    }
}

/// Place `mesh` by `transform`, voxelise it on `labels`' grid (ray parity, closed mesh
/// required) and set the voxels inside to `id` where `overwrite` allows the current label.
/// Returns the number of voxels set (including any that already held `id`).
pub fn paint_mesh(
    labels: &mut LabelVolume,
    mesh: &TriMesh,
    transform: &Transform,
    id: u8,
    overwrite: &OverwriteRule,
) -> Result<usize, ImageError> {
    let placed = mesh.transformed(transform)?;
    let mask = voxelise(&placed, labels)?;
    let mut n = 0;
    for (l, &m) in labels.data_mut().iter_mut().zip(mask.data()) {
        if m && overwrite.allows(*l) {
            *l = id;
            n += 1;
        }
    }
    Ok(n)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn orientation_and_symbolic_tie_break() {
        let a = [0, 0];
        let b = [4, 0];
        // Left of a→b is positive.
        assert_eq!(orient(a, b, [1, 3]), 12);
        assert_eq!(orient(a, b, [1, -3]), -12);
        // On the line y = 0: p + (ε, ε²) is above it → +1; reversed edge → −1.
        assert_eq!(orient_sos(a, b, [2, 0]), (0, 1));
        assert_eq!(orient_sos(b, a, [2, 0]), (0, -1));
        // On a vertical edge x = 0 going up: p + ε lies to the right → −1.
        assert_eq!(orient_sos([0, 0], [0, 5], [0, 2]).1, -1);
        assert_eq!(orient_sos([0, 5], [0, 0], [0, 2]).1, 1);
        // Large coordinates do not overflow i128.
        let big = 1i64 << 60;
        assert_eq!(
            orient([-big, -big], [big, -big], [0, big]),
            4 * (big as i128) * (big as i128)
        );
    }

    #[test]
    fn point_on_shared_edge_is_in_exactly_one_triangle() {
        // Square split along its diagonal; points on the diagonal, on the outer edges and
        // at the vertices must fall in exactly one triangle, or none on the far edges.
        let (p0, p1, p2, p3) = ([0, 0], [4, 0], [4, 4], [0, 4]);
        let tris = [[p0, p1, p2], [p0, p2, p3]];
        let inside = |t: &[[i64; 2]; 3], p: [i64; 2]| {
            let s = orient(t[0], t[1], t[2]).signum() as i8;
            orient_sos(t[0], t[1], p).1 == s
                && orient_sos(t[1], t[2], p).1 == s
                && orient_sos(t[2], t[0], p).1 == s
        };
        for p in [
            [2, 2],
            [1, 1],
            [0, 0],
            [2, 0],
            [0, 2],
            [4, 4],
            [4, 2],
            [2, 4],
            [3, 1],
        ] {
            let n = tris.iter().filter(|t| inside(t, p)).count();
            // p + (ε, ε²) lies in the open square iff x ∈ [0, 4) and y ∈ [0, 4).
            let want = usize::from(p[0] < 4 && p[1] < 4);
            assert_eq!(n, want, "{p:?}");
        }
    }

    #[test]
    fn index_range_clips_to_grid() {
        assert_eq!(index_range(-3.5, 2.2, 10), Some((0, 2)));
        assert_eq!(index_range(1.0, 1.0, 10), Some((1, 1)));
        assert_eq!(index_range(1.2, 1.8, 10), None);
        assert_eq!(index_range(8.5, 30.0, 10), Some((9, 9)));
        assert_eq!(index_range(10.5, 30.0, 10), None);
    }

    #[test]
    fn welding_is_bit_exact_with_signed_zero_merged() {
        let mut w = Welder::default();
        w.triangle([[0.0, 1.0, 2.0], [-0.0, 1.0, 2.0], [1.0, 1.0, 2.0 + 1e-15]]);
        w.triangle([[1.0, 1.0, 2.0], [1.0, 1.0, 2.0 + 1e-15], [0.0, 1.0, 2.0]]);
        assert_eq!(w.mesh.vertices.len(), 3);
        assert_eq!(w.mesh.triangles, vec![[0, 0, 1], [2, 1, 0]]);
    }

    #[test]
    fn winding_number_of_a_tetrahedron() {
        let m = TriMesh {
            vertices: vec![
                [0.0, 0.0, 0.0],
                [1.0, 0.0, 0.0],
                [0.0, 1.0, 0.0],
                [0.0, 0.0, 1.0],
            ],
            triangles: vec![[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]],
        };
        assert!((m.signed_volume() - 1.0 / 6.0).abs() < 1e-15);
        assert!((m.winding_number([0.1, 0.1, 0.1]) - 1.0).abs() < 1e-12);
        assert!(m.winding_number([1.0, 1.0, 1.0]).abs() < 1e-12);
        let one = TriMesh {
            vertices: m.vertices.clone(),
            triangles: vec![[0, 1, 2]],
        };
        // Just behind a single triangle (normal +z, point at z = −10⁻⁹, the "inside" side)
        // it subtends half the sphere: w → +½; just in front, −½; far away, → 0.
        let w = one.winding_number([0.25, 0.25, -1e-9]);
        assert!((w - 0.5).abs() < 1e-6, "{w}");
        let w = one.winding_number([0.25, 0.25, 1e-9]);
        assert!((w + 0.5).abs() < 1e-6, "{w}");
        assert!(one.winding_number([0.25, 0.25, 1e6]).abs() < 1e-9);
    }
}
