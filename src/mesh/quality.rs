//! Element quality and the mesh report (the paper's Table 2 where it applies to hexes).
//!
//! * Scaled Jacobian of a hex8: at each corner `c` with edge neighbours `(i, j, k)` of
//!   [`HEX8_CORNER_EDGES`], `σ_c = det[ê_ci ê_cj ê_ck]` with `ê = (x_n − x_c)/|x_n − x_c|`;
//!   the element's value is `min_c σ_c ∈ [−1, 1]`, 1 for a cuboid (so exactly 1 for the
//!   unsmoothed voxel mesh of an orthogonal grid), ≤ 0 for an inverted corner.
//! * Edge aspect ratio: longest over shortest of the 12 edges (1 for a cube).

use serde::Serialize;

use super::model::{det3, norm, sub, Mesh, Solids, HEX8_CORNER_EDGES, HEX8_EDGES};
use crate::image::ops::ResampleReport;

/// Scaled Jacobian of a hex8 with corners `x` (see the module documentation).
pub fn hex8_scaled_jacobian(x: &[[f64; 3]; 8]) -> f64 {
    let mut worst = f64::INFINITY;
    for (c, e) in HEX8_CORNER_EDGES.iter().enumerate() {
        let u = e.map(|n| {
            let d = sub(x[n], x[c]);
            let m = norm(d);
            if m > 0.0 {
                d.map(|v| v / m)
            } else {
                [0.0; 3]
            }
        });
        worst = worst.min(det3(u[0], u[1], u[2]));
    }
    worst
}

/// Longest over shortest edge of a hex8 (`∞` for a collapsed edge).
pub fn hex8_edge_aspect_ratio(x: &[[f64; 3]; 8]) -> f64 {
    let (mut lo, mut hi) = (f64::INFINITY, 0.0f64);
    for [a, b] in HEX8_EDGES {
        let l = norm(sub(x[b], x[a]));
        lo = lo.min(l);
        hi = hi.max(l);
    }
    if lo > 0.0 {
        hi / lo
    } else {
        f64::INFINITY
    }
}

/// Scaled Jacobian of every solid element, in element order.
pub fn scaled_jacobians(mesh: &Mesh) -> Vec<f64> {
    match &mesh.solids {
        Solids::Hex8(v) => (0..v.len())
            .map(|e| hex8_scaled_jacobian(&mesh.hex_corners(e)))
            .collect(),
    }
}

/// Upper bin edges of the scaled-Jacobian histogram; the first bin is `(−∞, 0]`.
pub const JACOBIAN_BINS: [f64; 6] = [0.0, 0.2, 0.4, 0.6, 0.8, 1.0];

/// Quality figures of a mesh.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct QualitySummary {
    /// Element kind.
    pub kind: String,
    /// Number of solid elements.
    pub elements: usize,
    /// Number of nodes.
    pub nodes: usize,
    /// Number of shell elements.
    pub shells: usize,
    /// Minimum scaled Jacobian.
    pub min_scaled_jacobian: f64,
    /// Mean scaled Jacobian.
    pub avg_scaled_jacobian: f64,
    /// Mean edge aspect ratio.
    pub avg_edge_aspect_ratio: f64,
    /// Worst (largest) edge aspect ratio.
    pub max_edge_aspect_ratio: f64,
    /// Element counts with scaled Jacobian in `(−∞,0], (0,0.2], …, (0.8,1]`.
    pub jacobian_histogram: [usize; 6],
}

impl QualitySummary {
    /// The quality figures of `mesh`.
    pub fn of(mesh: &Mesh) -> Self {
        let n = mesh.solids.len();
        let (mut jmin, mut jsum, mut asum, mut amax) = (f64::INFINITY, 0.0, 0.0, 0.0f64);
        let mut hist = [0usize; 6];
        for e in 0..n {
            let x = mesh.hex_corners(e);
            let j = hex8_scaled_jacobian(&x);
            let a = hex8_edge_aspect_ratio(&x);
            jmin = jmin.min(j);
            jsum += j;
            asum += a;
            amax = amax.max(a);
            let bin = JACOBIAN_BINS.iter().position(|&t| j <= t).unwrap_or(5);
            hist[bin] += 1;
        }
        let d = n.max(1) as f64;
        Self {
            kind: mesh.solids.kind().to_string(),
            elements: n,
            nodes: mesh.nodes.len(),
            shells: mesh.shells.len(),
            min_scaled_jacobian: if n > 0 { jmin } else { f64::NAN },
            avg_scaled_jacobian: jsum / d,
            avg_edge_aspect_ratio: asum / d,
            max_edge_aspect_ratio: amax,
            jacobian_histogram: hist,
        }
    }
}

/// One structure's fidelity: mesh volume against image volume.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct StructureFidelity {
    /// Structure id (after merges).
    pub id: u8,
    /// Structure key.
    pub key: String,
    /// Solid elements.
    pub elements: usize,
    /// Sum of the element volumes, m³.
    pub mesh_volume_m3: f64,
    /// Input voxel count (after merges) × input voxel volume, m³.
    pub image_volume_m3: f64,
    /// `100 (V_mesh − V_image) / V_image`, %.
    pub difference_percent: f64,
    /// Present in the image, no element in the mesh.
    pub vanished: bool,
    /// Vanished or `|difference|` above the tolerance.
    pub flagged: bool,
}

/// One membrane's shells.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct MembraneSummary {
    /// Membrane structure id.
    pub id: u8,
    /// Membrane key.
    pub key: String,
    /// Number of quad shells.
    pub quads: usize,
    /// Total area, m².
    pub area_m2: f64,
}

/// What [`build_mesh`](super::build_mesh) made and how well it keeps the image.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct MeshReport {
    /// Element size, m.
    pub element_size: f64,
    /// Dims of the meshed (resampled) grid.
    pub grid_dims: [usize; 3],
    /// The memory estimate made before building, bytes.
    pub memory_estimate_bytes: u64,
    /// The resampler's report; `None` when the volume was meshed on its own grid.
    pub resample: Option<ResampleReport>,
    /// Quality figures.
    pub quality: QualitySummary,
    /// Exterior facets.
    pub exterior_facets: usize,
    /// Interface facets over all structure pairs.
    pub interface_facets: usize,
    /// Per structure present in the image (after merges), ascending id.
    pub structures: Vec<StructureFidelity>,
    /// Per generated membrane, table order.
    pub membranes: Vec<MembraneSummary>,
    /// Relative tolerance used for flagging.
    pub volume_tolerance: f64,
    /// Warnings: vanished or changed structures, empty or skipped membranes.
    pub warnings: Vec<String>,
}

impl MeshReport {
    /// The flagged structures.
    pub fn flagged(&self) -> Vec<&StructureFidelity> {
        self.structures.iter().filter(|s| s.flagged).collect()
    }
}

impl std::fmt::Display for MeshReport {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let q = &self.quality;
        writeln!(
            f,
            "mesh: {} at h = {:.3} mm, grid {:?}, memory estimate {:.1} MiB",
            q.kind,
            self.element_size * 1e3,
            self.grid_dims,
            self.memory_estimate_bytes as f64 / (1u64 << 20) as f64
        )?;
        match &self.resample {
            Some(r) => writeln!(
                f,
                "label volume resampled label-aware, sigma {:.3} mm; {} structures rescued as thin",
                r.sigma_m * 1e3,
                r.labels.iter().filter(|c| c.rescued).count()
            )?,
            None => writeln!(f, "label volume meshed on its own grid (h = voxel size)")?,
        }
        writeln!(f, "{:<28}{:>14}", "No. of elements", q.elements)?;
        writeln!(f, "{:<28}{:>14}", "No. of nodes", q.nodes)?;
        writeln!(f, "{:<28}{:>14}", "No. of shells", q.shells)?;
        writeln!(
            f,
            "{:<28}{:>14.4}",
            "Av. aspect ratio", q.avg_edge_aspect_ratio
        )?;
        writeln!(
            f,
            "{:<28}{:>14.4}",
            "Max. aspect ratio", q.max_edge_aspect_ratio
        )?;
        writeln!(
            f,
            "{:<28}{:>14.4}",
            "Av. scaled Jacobian", q.avg_scaled_jacobian
        )?;
        writeln!(
            f,
            "{:<28}{:>14.4}",
            "Min. scaled Jacobian", q.min_scaled_jacobian
        )?;
        write!(f, "scaled Jacobian histogram  ")?;
        let mut lo = "-inf".to_string();
        for (b, &n) in q.jacobian_histogram.iter().enumerate() {
            write!(f, " ({lo},{}]:{n}", JACOBIAN_BINS[b])?;
            lo = JACOBIAN_BINS[b].to_string();
        }
        writeln!(f)?;
        writeln!(
            f,
            "exterior facets {}, interface facets {}",
            self.exterior_facets, self.interface_facets
        )?;
        writeln!(
            f,
            "\n id  structure                  elements     mesh_cm3    image_cm3     diff"
        )?;
        for s in &self.structures {
            writeln!(
                f,
                "{:3}  {:<24}{:>11}  {:>11.3}  {:>11.3}  {:>+7.2} %{}",
                s.id,
                s.key,
                s.elements,
                s.mesh_volume_m3 * 1e6,
                s.image_volume_m3 * 1e6,
                s.difference_percent,
                if s.vanished {
                    "  VANISHED"
                } else if s.flagged {
                    "  FLAGGED"
                } else {
                    ""
                }
            )?;
        }
        writeln!(f, "\n id  membrane                      quads     area_cm2")?;
        for m in &self.membranes {
            writeln!(
                f,
                "{:3}  {:<24}{:>11}  {:>11.3}",
                m.id,
                m.key,
                m.quads,
                m.area_m2 * 1e4
            )?;
        }
        if !self.warnings.is_empty() {
            writeln!(
                f,
                "\nwarnings (tolerance {:.0} %):",
                100.0 * self.volume_tolerance
            )?;
            for w in &self.warnings {
                writeln!(f, "  - {w}")?;
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mesh::model::HEX8_CORNERS;

    fn cube() -> [[f64; 3]; 8] {
        HEX8_CORNERS.map(|c| c.map(|x| x as f64))
    }

    #[test]
    fn scaled_jacobian_of_cube_box_sheared_and_inverted() {
        assert_eq!(hex8_scaled_jacobian(&cube()), 1.0);
        let bx = cube().map(|p| [p[0] * 3.0, p[1] * 0.5, p[2] * 2.0]);
        assert!((hex8_scaled_jacobian(&bx) - 1.0).abs() < 1e-15);
        assert!((hex8_edge_aspect_ratio(&bx) - 6.0).abs() < 1e-12);
        // Shear x += z: at corner 0, edges x̂, ŷ, (1,0,1)/√2 → det = 1/√2.
        let sh = cube().map(|p| [p[0] + p[2], p[1], p[2]]);
        assert!((hex8_scaled_jacobian(&sh) - 0.5f64.sqrt()).abs() < 1e-12);
        assert!((hex8_edge_aspect_ratio(&sh) - 2f64.sqrt()).abs() < 1e-12);
        // Swapping two corners' positions inverts corners.
        let mut bad = cube();
        bad.swap(0, 6);
        assert!(hex8_scaled_jacobian(&bad) < 0.0);
    }
}
