//! Named pressure sensors: points located in the elements of a [`Selection`] (the brain),
//! reporting the pressure interpolated at the point.
//!
//! **Location** (reference configuration; a sensor moves with the material, as a
//! transducer fixed in the tissue would): the first selected element, in ascending global
//! order, that contains the point. Hex8: the inverse of the trilinear map
//! x(ξ) = Σ_I N_I(ξ) X_I, N_I = (1 + ξ ξ_I)(1 + η η_I)(1 + ζ ζ_I)/8 (VTK node order, see
//! [`crate::solver::hex8`]), solved by Newton's method from ξ = 0 (one step for the
//! mesher's parallelepipeds), inside when |ξ|, |η|, |ζ| ≤ 1 (+10⁻⁹). Tet4: barycentric
//! coordinates λ from [x1 − x0, x2 − x0, x3 − x0] (λ1, λ2, λ3) = p − x0, λ0 = 1 − Σ, inside
//! when every λ ≥ −10⁻⁹. Tet10 (the mesher's quadratic tetrahedra are straight-sided, their
//! mid-edge nodes at the edge midpoints): the same barycentric test on its 4 corners. A
//! point in no selected element is an error naming the sensor and the point in mm.
//!
//! **Interpolation.** Element pressures are constant per element (a tet10's is its
//! volume average over the Gauss points, [`crate::solver::Scratch::tet10_stress`]). Each
//! corner node I of the containing element gets the nodal value p_I = Σ_s V0_s p_s / Σ_s V0_s over the selected
//! elements s that have node I as a corner (V0 the reference volumes: only the brain is averaged,
//! never the CSF or skull beside it), and the sensor reads p = Σ_I N_I(ξ) p_I. The result is
//! a fixed linear combination Σ_s w_s p_s (Σ w_s = 1) precomputed at location
//! ([`LocatedSensor::weights`]). On a uniform grid, a node whose neighbour elements are all
//! selected gets the exact value of a linear field (the neighbours' centroids are symmetric
//! about it), so a sensor in an element away from the selection's boundary reproduces a
//! linear pressure field exactly; next to the boundary the one-sided average is first-order.
//! At the default sites of the default head (tests/injury_default_head.rs), a linear field
//! is read exactly at the parietal and occipital sites at 4 mm and within 0.05 |∇p| h at
//! the others, whose element has CSF among its node neighbours.
//!
//! **Default sensors** ([`default_sensors`]): the four transducer sites of Nahum et al. 1977
//! in the embedded default head ([`crate::anatomy::default_head()`], RAS, mm; brain centroid
//! c = (0.0, −20.6, 9.1) mm). On the exact mid-sagittal plane the default head has the
//! CSF-filled interhemispheric fissure (up to 23 mm of CSF between the frontal brain and the
//! bone along the impact line), so the sagittal sites are placed 8 mm right of it (x = 8 mm),
//! where the cortex reaches the inner table. Each point is on a ray from
//! c' = (8, −20.6, 9.1) mm (the parietal: from c), 8 mm deeper than the last brain voxel
//! before the first skull voxel on that ray, rounded to 1 mm:
//! - frontal [`FRONTAL_MM`] = (8, 23, 53): along (0, cos 45°, sin 45°), against the impact
//!   direction (0, −cos 45°, −sin 45°), i.e. under the frontal bone at the impact site
//!   (white matter; last brain voxel at 69.5 mm, skull at 74 mm on the ray);
//! - parietal [`PARIETAL_MM`] = (42, −21, 52): superior-lateral (right), along
//!   (sin 45°, 0, cos 45°) from c in its coronal plane y = −21 mm. The sutures are not
//!   segmented in the default head; the coronal suture runs from bregma (near the vertex,
//!   about y = −10…0 mm in an MNI-like frame, close to the Cz electrode site) down and
//!   forwards to the pterion, so this plane lies about 1–2 cm behind it, and z = 52 mm is
//!   well above the squamosal suture;
//! - occipital [`OCCIPITAL_MM`] = (8, −90, 9): straight posterior (0, −1, 0), in the
//!   occipital lobe above the tentorium (grey matter);
//! - posterior fossa [`POSTERIOR_FOSSA_MM`] = (8, −70, −41): along the impact direction
//!   (0, −cos 45°, −sin 45°) into the cerebellum (grey matter), the largest contrecoup region.
//!
//! The nearest skull voxel is 10–12 mm from each point (tests/injury_default_head.rs checks
//! ≤ 15 mm and that each point lies in the brain of the head meshed at 4 and 6 mm).

use std::collections::BTreeMap;

use nalgebra::{Matrix3, Vector3};
use serde::{Deserialize, Serialize};

use super::tracker::{InjuryTracker, Selection};
use super::InjuryError;
use crate::solver::Mesh;

/// Frontal transducer site in the default head (mm, RAS); module doc.
pub const FRONTAL_MM: [f64; 3] = [8.0, 23.0, 53.0];
/// Parietal transducer site in the default head (mm, RAS); module doc.
pub const PARIETAL_MM: [f64; 3] = [42.0, -21.0, 52.0];
/// Occipital transducer site in the default head (mm, RAS); module doc.
pub const OCCIPITAL_MM: [f64; 3] = [8.0, -90.0, 9.0];
/// Posterior fossa transducer site in the default head (mm, RAS); module doc.
pub const POSTERIOR_FOSSA_MM: [f64; 3] = [8.0, -70.0, -41.0];

use crate::solver::hex8::HEX8_NATURAL as HEX_NATURAL;

/// Tolerance of the inside tests (natural / barycentric coordinates).
const INSIDE_TOL: f64 = 1e-9;

/// A named point (m, RAS).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Sensor {
    /// Name (unique within a [`SensorSet`]).
    pub name: String,
    /// Position in the reference configuration (m).
    pub position: [f64; 3],
}

impl Sensor {
    /// A sensor at `position` (m).
    pub fn new(name: impl Into<String>, position: [f64; 3]) -> Self {
        Sensor {
            name: name.into(),
            position,
        }
    }

    /// A sensor at `position_mm` (mm), converted to metres.
    pub fn from_mm(name: impl Into<String>, position_mm: [f64; 3]) -> Self {
        Self::new(name, position_mm.map(|c| c * 1e-3))
    }
}

/// The four Nahum sites of the default head (module doc): `frontal`, `parietal`,
/// `occipital`, `posterior_fossa`.
pub fn default_sensors() -> Vec<Sensor> {
    vec![
        Sensor::from_mm("frontal", FRONTAL_MM),
        Sensor::from_mm("parietal", PARIETAL_MM),
        Sensor::from_mm("occipital", OCCIPITAL_MM),
        Sensor::from_mm("posterior_fossa", POSTERIOR_FOSSA_MM),
    ]
}

/// A sensor with its containing element and interpolation weights.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct LocatedSensor {
    /// The sensor.
    pub sensor: Sensor,
    /// Global solid index of the containing element.
    pub element: u32,
    /// Natural coordinates (ξ, η, ζ) in a hex8, or barycentric (λ1, λ2, λ3) in a tet4.
    pub natural: [f64; 3],
    /// (selection slot, global element, weight): the reading is Σ w · `value[slot]`; the
    /// weights sum to 1.
    pub weights: Vec<(u32, u32, f64)>,
}

/// Located sensors (module doc).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SensorSet {
    located: Vec<LocatedSensor>,
    selection_len: usize,
}

/// Corner node indices and coordinates of global solid element `e` (hexahedra, linear
/// tetrahedra, quadratic tetrahedra: [`Mesh::solid_corners`]).
fn element_nodes(mesh: &Mesh, e: usize) -> (&[u32], Vec<[f64; 3]>) {
    let conn = mesh.solid_corners(e);
    let x = conn.iter().map(|&n| mesh.nodes[n as usize]).collect();
    (conn, x)
}

/// Shape functions of a hex8 at ξ.
fn hex_shape(xi: [f64; 3]) -> [f64; 8] {
    HEX_NATURAL.map(|n| 0.125 * (1.0 + xi[0] * n[0]) * (1.0 + xi[1] * n[1]) * (1.0 + xi[2] * n[2]))
}

/// Natural coordinates of `p` in the hex8 with corners `x`, if inside.
fn hex_inverse(x: &[[f64; 3]], p: [f64; 3]) -> Option<[f64; 3]> {
    let mut xi = [0.0; 3];
    for _ in 0..30 {
        let n = hex_shape(xi);
        let mut r = Vector3::from(p);
        let mut j = Matrix3::zeros();
        for (i, (xn, nat)) in x.iter().zip(&HEX_NATURAL).enumerate() {
            let d = [
                0.125 * nat[0] * (1.0 + xi[1] * nat[1]) * (1.0 + xi[2] * nat[2]),
                0.125 * nat[1] * (1.0 + xi[0] * nat[0]) * (1.0 + xi[2] * nat[2]),
                0.125 * nat[2] * (1.0 + xi[0] * nat[0]) * (1.0 + xi[1] * nat[1]),
            ];
            for a in 0..3 {
                r[a] -= n[i] * xn[a];
                for b in 0..3 {
                    j[(a, b)] += xn[a] * d[b];
                }
            }
        }
        let step = j.try_inverse()? * r;
        for a in 0..3 {
            xi[a] += step[a];
        }
        if !xi.iter().all(|c| c.is_finite() && c.abs() < 10.0) {
            return None;
        }
        if step.norm() < 1e-13 {
            break;
        }
    }
    xi.iter().all(|c| c.abs() <= 1.0 + INSIDE_TOL).then_some(xi)
}

/// Barycentric (λ1, λ2, λ3) of `p` in the tet4 with corners `x`, if inside.
fn tet_inverse(x: &[[f64; 3]], p: [f64; 3]) -> Option<[f64; 3]> {
    let e = |i: usize| Vector3::new(x[i][0] - x[0][0], x[i][1] - x[0][1], x[i][2] - x[0][2]);
    let m = Matrix3::from_columns(&[e(1), e(2), e(3)]);
    let l = m.try_inverse()? * Vector3::new(p[0] - x[0][0], p[1] - x[0][1], p[2] - x[0][2]);
    let l0 = 1.0 - l.sum();
    (l0 >= -INSIDE_TOL && l.iter().all(|&c| c >= -INSIDE_TOL)).then_some([l[0], l[1], l[2]])
}

fn volume_of(x: &[[f64; 3]]) -> f64 {
    if x.len() == 8 {
        let a: [[f64; 3]; 8] = std::array::from_fn(|i| x[i]);
        crate::solver::hex8::volume_derivatives(&a).1
    } else {
        let a: [[f64; 3]; 4] = std::array::from_fn(|i| x[i]);
        crate::solver::tet4::volume_derivatives(&a).1
    }
}

impl SensorSet {
    /// Locates `sensors` in the elements of `selection` of `mesh` and precomputes the
    /// interpolation weights (module doc). Errors: an empty or repeated name, a non-finite
    /// position, a selected element index beyond the mesh, a point in no selected element
    /// (naming the sensor and the point in mm).
    pub fn locate(
        sensors: Vec<Sensor>,
        mesh: &Mesh,
        selection: &Selection,
    ) -> Result<Self, InjuryError> {
        let ne = mesh.solid_count();
        if let Some(&last) = selection.elements().last() {
            if last as usize >= ne {
                return Err(InjuryError::Mismatch {
                    what: format!("sensor selection element {last}"),
                    reason: format!("out of range: the mesh has {ne} solid elements"),
                });
            }
        }
        for (i, s) in sensors.iter().enumerate() {
            if s.name.trim().is_empty() {
                return Err(InjuryError::BadSensor {
                    name: s.name.clone(),
                    reason: format!("sensor {i} has an empty name"),
                });
            }
            if sensors[..i].iter().any(|t| t.name == s.name) {
                return Err(InjuryError::BadSensor {
                    name: s.name.clone(),
                    reason: "the name is used twice".into(),
                });
            }
            if !s.position.iter().all(|c| c.is_finite()) {
                return Err(InjuryError::BadSensor {
                    name: s.name.clone(),
                    reason: format!("position {:?} m is not finite", s.position),
                });
            }
        }
        let mut located = Vec::with_capacity(sensors.len());
        for s in sensors {
            let p = s.position;
            let mut found = None;
            for &e in selection.elements() {
                let (_, x) = element_nodes(mesh, e as usize);
                let (mut lo, mut hi) = ([f64::INFINITY; 3], [f64::NEG_INFINITY; 3]);
                for c in &x {
                    for k in 0..3 {
                        lo[k] = lo[k].min(c[k]);
                        hi[k] = hi[k].max(c[k]);
                    }
                }
                let pad = 1e-9 * (hi[0] - lo[0]).max(hi[1] - lo[1]).max(hi[2] - lo[2]);
                if (0..3).any(|k| p[k] < lo[k] - pad || p[k] > hi[k] + pad) {
                    continue;
                }
                let nat = if x.len() == 8 {
                    hex_inverse(&x, p)
                } else {
                    tet_inverse(&x, p)
                };
                if let Some(nat) = nat {
                    found = Some((e, nat));
                    break;
                }
            }
            let Some((element, natural)) = found else {
                return Err(InjuryError::SensorOutside {
                    name: s.name.clone(),
                    point_mm: p.map(|c| c * 1e3),
                    reason: format!(
                        "not inside any element of the selection ({})",
                        selection.keys().join(", ")
                    ),
                });
            };
            let weights = Self::weights(mesh, selection, element as usize, natural);
            located.push(LocatedSensor {
                sensor: s,
                element,
                natural,
                weights,
            });
        }
        Ok(SensorSet {
            located,
            selection_len: selection.len(),
        })
    }

    /// Weights Σ_I N_I V0_s / W_I over the selected elements s around the nodes I of the
    /// containing element (module doc).
    fn weights(
        mesh: &Mesh,
        selection: &Selection,
        element: usize,
        natural: [f64; 3],
    ) -> Vec<(u32, u32, f64)> {
        let (conn, _) = element_nodes(mesh, element);
        let conn = conn.to_vec();
        let shape: Vec<f64> = if conn.len() == 8 {
            hex_shape(natural).to_vec()
        } else {
            let l0 = 1.0 - natural[0] - natural[1] - natural[2];
            vec![l0, natural[0], natural[1], natural[2]]
        };
        // Per corner: (slot, element, V0) of the selected elements holding that node.
        let mut around: Vec<Vec<(u32, u32, f64)>> = vec![Vec::new(); conn.len()];
        for (slot, &e) in selection.elements().iter().enumerate() {
            let (c, x) = element_nodes(mesh, e as usize);
            if !c.iter().any(|n| conn.contains(n)) {
                continue;
            }
            let v0 = volume_of(&x);
            for (corner, node) in conn.iter().enumerate() {
                if c.contains(node) {
                    around[corner].push((slot as u32, e, v0));
                }
            }
        }
        let mut w: BTreeMap<(u32, u32), f64> = BTreeMap::new();
        for (corner, list) in around.iter().enumerate() {
            let total: f64 = list.iter().map(|x| x.2).sum();
            for &(slot, e, v0) in list {
                *w.entry((slot, e)).or_insert(0.0) += shape[corner] * v0 / total;
            }
        }
        w.into_iter().map(|((s, e), x)| (s, e, x)).collect()
    }

    /// The located sensors, in the order given.
    pub fn sensors(&self) -> &[LocatedSensor] {
        &self.located
    }

    /// Sensor names, in order.
    pub fn names(&self) -> Vec<&str> {
        self.located
            .iter()
            .map(|l| l.sensor.name.as_str())
            .collect()
    }

    /// Index of the sensor named `name`; error if there is none.
    pub fn index(&self, name: &str) -> Result<usize, InjuryError> {
        self.located
            .iter()
            .position(|l| l.sensor.name == name)
            .ok_or_else(|| InjuryError::BadSensor {
                name: name.to_string(),
                reason: format!("no such sensor (have: {})", self.names().join(", ")),
            })
    }

    /// Interpolates a per-element field `values` (one per selection slot, SI) at every
    /// sensor. Error if its length is not the selection's.
    pub fn interpolate(&self, values: &[f64]) -> Result<Vec<f64>, InjuryError> {
        if values.len() != self.selection_len {
            return Err(InjuryError::Mismatch {
                what: "SensorSet::interpolate".into(),
                reason: format!(
                    "{} values for a selection of {} elements",
                    values.len(),
                    self.selection_len
                ),
            });
        }
        Ok(self
            .located
            .iter()
            .map(|l| {
                l.weights
                    .iter()
                    .map(|&(s, _, w)| w * values[s as usize])
                    .sum()
            })
            .collect())
    }

    /// Current pressure (Pa) at every sensor from the tracker's last sample. Error if the
    /// tracker's selection is not the one the sensors were located in.
    pub fn pressures(&self, tracker: &InjuryTracker) -> Result<Vec<f64>, InjuryError> {
        let sel = tracker.selection().elements();
        let same = sel.len() == self.selection_len
            && self
                .located
                .iter()
                .flat_map(|l| &l.weights)
                .all(|&(s, e, _)| sel[s as usize] == e);
        if !same {
            return Err(InjuryError::Mismatch {
                what: "SensorSet::pressures".into(),
                reason: "the tracker's selection is not the one the sensors were located in".into(),
            });
        }
        let state = tracker.state();
        Ok(self
            .located
            .iter()
            .map(|l| {
                l.weights
                    .iter()
                    .map(|&(s, _, w)| w * state.elements[s as usize].current.pressure)
                    .sum()
            })
            .collect())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::solver::block;

    fn grid_mesh(n: [usize; 3], size: [f64; 3], tets: bool) -> Mesh {
        let nodes = block::nodes(n, size);
        if tets {
            let tet = block::tetrahedra(n);
            Mesh {
                nodes,
                tet_material: vec![0; tet.len()],
                tet,
                ..Mesh::default()
            }
        } else {
            let hex = block::hexahedra(n);
            Mesh {
                nodes,
                hex_material: vec![0; hex.len()],
                hex,
                ..Mesh::default()
            }
        }
    }

    fn all(mesh: &Mesh) -> Selection {
        let ne = mesh.solid_count();
        Selection::from_elements("block", (0..ne as u32).collect()).unwrap()
    }

    fn centroid(mesh: &Mesh, e: usize) -> [f64; 3] {
        let (_, x) = element_nodes(mesh, e);
        let mut c = [0.0; 3];
        for p in &x {
            for k in 0..3 {
                c[k] += p[k] / x.len() as f64;
            }
        }
        c
    }

    #[test]
    fn linear_field_is_reproduced_away_from_the_boundary() {
        let f = |p: [f64; 3]| 1.0e5 + 2.0e6 * p[0] - 3.0e6 * p[1] + 5.0e5 * p[2];
        let size = [0.010, 0.012, 0.008];
        for tets in [false, true] {
            let mesh = grid_mesh([5, 5, 5], size, tets);
            let sel = all(&mesh);
            // Points in the middle cell (nodes 2..3 of 0..5: all interior).
            let pts = [
                [0.0051, 0.0055, 0.0039],
                [0.0043, 0.0069, 0.0034],
                [0.005, 0.006, 0.004],
            ];
            let sensors = pts
                .iter()
                .enumerate()
                .map(|(i, &p)| Sensor::new(format!("s{i}"), p))
                .collect();
            let set = SensorSet::locate(sensors, &mesh, &sel).unwrap();
            let values: Vec<f64> = (0..sel.len()).map(|e| f(centroid(&mesh, e))).collect();
            let got = set.interpolate(&values).unwrap();
            for (g, p) in got.iter().zip(&pts) {
                assert!(
                    (g - f(*p)).abs() < 1e-9 * f(*p),
                    "tets {tets}: {g} vs {}",
                    f(*p)
                );
            }
            for l in set.sensors() {
                let s: f64 = l.weights.iter().map(|w| w.2).sum();
                assert!((s - 1.0).abs() < 1e-12);
            }
            // A constant field is reproduced everywhere, also in a boundary corner.
            let corner =
                SensorSet::locate(vec![Sensor::new("c", [1e-4, 1e-4, 1e-4])], &mesh, &sel).unwrap();
            let got = corner.interpolate(&vec![7.0; sel.len()]).unwrap();
            assert!((got[0] - 7.0).abs() < 1e-12);
            // In the first cell: hexahedron 0 or one of its six tetrahedra.
            assert!(corner.sensors()[0].element < if tets { 6 } else { 1 });
        }
    }

    #[test]
    fn quadratic_tetrahedra_are_located_and_read_by_their_corners() {
        // Every other tetrahedron of a 5³ grid made quadratic: a linear field sampled at the
        // element centroids is read exactly in the interior, as on the linear mesh, and the
        // sensor in a quadratic element names its global index (after the linear ones).
        let f = |p: [f64; 3]| -4.0e4 + 1.0e6 * p[0] + 2.5e6 * p[1] - 7.0e5 * p[2];
        let size = [0.010, 0.012, 0.008];
        let lin = grid_mesh([5, 5, 5], size, true);
        let mixed = block::tet4_to_mixed(&lin.nodes, &lin.tet, |e| e % 2 == 1);
        let mesh = Mesh {
            nodes: mixed.nodes,
            tet_material: vec![0; mixed.tet.len()],
            tet: mixed.tet,
            tet10_material: vec![0; mixed.tet10.len()],
            tet10: mixed.tet10,
            ties: mixed.ties,
            ..Mesh::default()
        };
        assert_eq!(mesh.solid_count(), lin.tet.len());
        let sel =
            Selection::from_elements("block", (0..mesh.solid_count() as u32).collect()).unwrap();
        let pts = [
            [0.0051, 0.0055, 0.0039],
            [0.0043, 0.0069, 0.0034],
            [0.0046, 0.0062, 0.0041],
        ];
        let sensors = pts
            .iter()
            .enumerate()
            .map(|(i, &p)| Sensor::new(format!("s{i}"), p))
            .collect();
        let set = SensorSet::locate(sensors, &mesh, &sel).unwrap();
        let values: Vec<f64> = (0..sel.len()).map(|e| f(mesh.solid_centroid(e))).collect();
        let got = set.interpolate(&values).unwrap();
        for (g, p) in got.iter().zip(&pts) {
            assert!((g - f(*p)).abs() < 1e-9 * f(*p).abs(), "{g} vs {}", f(*p));
        }
        let nt = mesh.tet.len() as u32;
        assert!(
            set.sensors().iter().any(|l| l.element >= nt),
            "no sensor fell in a quadratic element: {:?}",
            set.sensors().iter().map(|l| l.element).collect::<Vec<_>>()
        );
        for l in set.sensors() {
            let s: f64 = l.weights.iter().map(|w| w.2).sum();
            assert!((s - 1.0).abs() < 1e-12);
            // The containing element is the same point-in-tet answer as on the linear mesh.
            let corners = mesh.solid_corners(l.element as usize);
            let x: Vec<[f64; 3]> = corners.iter().map(|&n| mesh.nodes[n as usize]).collect();
            assert!(tet_inverse(&x, l.sensor.position).is_some());
        }
        // A selection index beyond the mixed mesh is refused.
        let bad = Selection::from_elements("block", vec![mesh.solid_count() as u32]).unwrap();
        assert!(SensorSet::locate(vec![Sensor::new("a", pts[0])], &mesh, &bad).is_err());
    }

    #[test]
    fn hex_inverse_map_of_a_distorted_element() {
        let x = [
            [0.0, 0.0, 0.0],
            [1.1, 0.1, 0.0],
            [1.3, 1.2, 0.1],
            [-0.1, 0.9, 0.0],
            [0.1, 0.0, 1.0],
            [1.0, 0.2, 1.2],
            [1.2, 1.1, 1.1],
            [0.0, 1.0, 0.9],
        ];
        let xi = [0.3, -0.6, 0.45];
        let n = hex_shape(xi);
        let mut p = [0.0; 3];
        for (i, xn) in x.iter().enumerate() {
            for k in 0..3 {
                p[k] += n[i] * xn[k];
            }
        }
        let got = hex_inverse(&x, p).unwrap();
        for k in 0..3 {
            assert!((got[k] - xi[k]).abs() < 1e-12);
        }
        assert!(hex_inverse(&x, [3.0, 0.5, 0.5]).is_none());
        let t = [
            [0.0, 0.0, 0.0],
            [1.0, 0.0, 0.0],
            [0.0, 1.0, 0.0],
            [0.0, 0.0, 1.0],
        ];
        assert_eq!(
            tet_inverse(&t, [0.2, 0.3, 0.1]).map(|l| l.map(|c| (c * 10.0).round())),
            Some([2.0, 3.0, 1.0])
        );
        assert!(tet_inverse(&t, [0.6, 0.6, 0.1]).is_none());
    }

    #[test]
    fn sensor_errors_name_the_sensor() {
        let mesh = grid_mesh([2, 2, 2], [0.01; 3], false);
        let sel = Selection::from_elements("brain", vec![0, 1]).unwrap();
        // Element 0 and 1 cover x ∈ [0, 10] mm, y, z ∈ [0, 5] mm.
        let e = SensorSet::locate(vec![Sensor::from_mm("deep", [3.0, 8.0, 2.0])], &mesh, &sel)
            .unwrap_err();
        let msg = e.to_string();
        assert!(
            msg.contains("sensor deep at (3.00, 8.00, 2.00) mm"),
            "{msg}"
        );
        assert!(msg.contains("brain"), "{msg}");
        let two = vec![
            Sensor::from_mm("a", [1.0; 3]),
            Sensor::from_mm("a", [2.0; 3]),
        ];
        assert!(SensorSet::locate(two, &mesh, &sel)
            .unwrap_err()
            .to_string()
            .contains("twice"));
        let e = SensorSet::locate(vec![Sensor::new("", [0.0; 3])], &mesh, &sel).unwrap_err();
        assert!(matches!(e, InjuryError::BadSensor { .. }));
        let e = SensorSet::locate(vec![Sensor::new("nan", [f64::NAN, 0.0, 0.0])], &mesh, &sel)
            .unwrap_err();
        assert!(e.to_string().contains("nan"));
        let set =
            SensorSet::locate(vec![Sensor::from_mm("ok", [6.0, 2.0, 2.0])], &mesh, &sel).unwrap();
        assert_eq!(set.sensors()[0].element, 1);
        assert_eq!(set.index("ok").unwrap(), 0);
        assert!(set
            .index("frontal")
            .unwrap_err()
            .to_string()
            .contains("have: ok"));
        assert!(set.interpolate(&[1.0]).is_err());
    }

    #[test]
    fn default_sensors_are_in_metres() {
        let s = default_sensors();
        assert_eq!(s.len(), 4);
        assert_eq!(s[0].name, "frontal");
        assert_eq!(s[3].position, [0.008, -0.070, -0.041]);
    }
}
