//! Anatomical primitives: simple solids at documented coordinates, rasterised into masks.
//!
//! Used for the structures the public data does not resolve (eyes, optic nerves, sinuses,
//! mandible, vertebrae, spinal cord, venous sinuses, muscles, brain stem). Coordinates are
//! template-space (MNI) metres; [`rasterise`] maps each voxel centre of the target grid to
//! template space through a caller-given function, so a scaled head keeps its anatomy.

use crate::geom::{dist, dot, sub};
use crate::image::{Mask, Volume};

/// A solid that can say whether a template-space point (metres) lies inside it.
#[derive(Clone, Debug, PartialEq)]
pub enum Primitive {
    /// Ellipsoid with centre `c` and semi-axes `r` along x, y, z:
    /// Σ ((p_a − c_a)/r_a)² ≤ 1.
    Ellipsoid {
        /// Centre, m.
        c: [f64; 3],
        /// Semi-axes, m.
        r: [f64; 3],
    },
    /// A tube along a polyline whose radius varies linearly along each segment: p is inside
    /// if for some segment [a, b] with projection parameter t ∈ [0, 1] the distance from p
    /// to a + t(b − a) is at most r_a + t(r_b − r_a), or p lies within r of a vertex.
    Tube {
        /// Polyline vertices, m.
        points: Vec<[f64; 3]>,
        /// Radius at each vertex, m.
        radii: Vec<f64>,
    },
    /// Axis-aligned box [lo, hi].
    Box {
        /// Lower corner, m.
        lo: [f64; 3],
        /// Upper corner, m.
        hi: [f64; 3],
    },
}

impl Primitive {
    /// Whether template-space point `p` (m) is inside.
    pub fn contains(&self, p: [f64; 3]) -> bool {
        match self {
            Primitive::Ellipsoid { c, r } => {
                (0..3).map(|a| ((p[a] - c[a]) / r[a]).powi(2)).sum::<f64>() <= 1.0
            }
            Primitive::Tube { points, radii } => {
                if points.len() == 1 {
                    return dist(p, points[0]) <= radii[0];
                }
                points.windows(2).zip(radii.windows(2)).any(|(s, r)| {
                    let (a, b) = (s[0], s[1]);
                    let ab = sub(b, a);
                    let len2 = dot(ab, ab);
                    let t = if len2 > 0.0 {
                        (dot(sub(p, a), ab) / len2).clamp(0.0, 1.0)
                    } else {
                        0.0
                    };
                    let q = [a[0] + t * ab[0], a[1] + t * ab[1], a[2] + t * ab[2]];
                    dist(p, q) <= r[0] + t * (r[1] - r[0])
                })
            }
            Primitive::Box { lo, hi } => (0..3).all(|a| p[a] >= lo[a] && p[a] <= hi[a]),
        }
    }

    /// Template-space bounding box (lo, hi), m.
    pub fn bounds(&self) -> ([f64; 3], [f64; 3]) {
        match self {
            Primitive::Ellipsoid { c, r } => (
                [c[0] - r[0], c[1] - r[1], c[2] - r[2]],
                [c[0] + r[0], c[1] + r[1], c[2] + r[2]],
            ),
            Primitive::Tube { points, radii } => {
                let rmax = radii.iter().cloned().fold(0.0, f64::max);
                let mut lo = [f64::INFINITY; 3];
                let mut hi = [f64::NEG_INFINITY; 3];
                for p in points {
                    for a in 0..3 {
                        lo[a] = lo[a].min(p[a] - rmax);
                        hi[a] = hi[a].max(p[a] + rmax);
                    }
                }
                (lo, hi)
            }
            Primitive::Box { lo, hi } => (*lo, *hi),
        }
    }
}

/// The mask of voxels of `grid` whose centre, mapped to template space by `to_template`,
/// lies inside `prim`. Only the voxels whose *grid-space* centres fall inside the
/// primitive's bounding box mapped back by `to_grid` are tested, so the cost is the
/// primitive's size, not the grid's.
pub fn rasterise<T>(
    grid: &Volume<T>,
    prim: &Primitive,
    to_template: &dyn Fn([f64; 3]) -> [f64; 3],
    to_grid: &dyn Fn([f64; 3]) -> [f64; 3],
) -> Mask {
    let mut mask = grid.like(false);
    let (lo, hi) = prim.bounds();
    // Voxel-index bounds of the eight mapped corners.
    let mut vlo = [f64::INFINITY; 3];
    let mut vhi = [f64::NEG_INFINITY; 3];
    for c in 0..8 {
        let corner = [
            if c & 1 == 0 { lo[0] } else { hi[0] },
            if c & 2 == 0 { lo[1] } else { hi[1] },
            if c & 4 == 0 { lo[2] } else { hi[2] },
        ];
        let v = grid.world_to_voxel(to_grid(corner));
        for a in 0..3 {
            vlo[a] = vlo[a].min(v[a]);
            vhi[a] = vhi[a].max(v[a]);
        }
    }
    let dims = grid.dims();
    let range = |a: usize| {
        let l = (vlo[a].floor() - 1.0).max(0.0) as usize;
        let h = ((vhi[a].ceil() + 1.0).max(0.0) as usize).min(dims[a] - 1);
        l..=h
    };
    for k in range(2) {
        for j in range(1) {
            for i in range(0) {
                let p = to_template(grid.voxel_to_world([i as f64, j as f64, k as f64]));
                if prim.contains(p) {
                    mask.set(i, j, k, true);
                }
            }
        }
    }
    mask
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::image::axis_aligned_affine;

    #[test]
    fn contains_matches_the_definitions() {
        let e = Primitive::Ellipsoid {
            c: [0.0; 3],
            r: [2.0, 1.0, 1.0],
        };
        assert!(e.contains([1.9, 0.0, 0.0]) && !e.contains([0.0, 1.1, 0.0]));
        let t = Primitive::Tube {
            points: vec![[0.0; 3], [10.0, 0.0, 0.0]],
            radii: vec![1.0, 3.0],
        };
        assert!(t.contains([5.0, 1.9, 0.0]) && !t.contains([5.0, 2.1, 0.0]));
        assert!(t.contains([10.0, 0.0, 2.9]) && !t.contains([-1.1, 0.0, 0.0]));
        let b = Primitive::Box {
            lo: [0.0; 3],
            hi: [1.0; 3],
        };
        assert!(b.contains([1.0, 0.5, 0.0]) && !b.contains([1.01, 0.5, 0.0]));
    }

    #[test]
    fn rasterised_sphere_has_the_analytic_volume() {
        let g = Volume::new([40, 40, 40], axis_aligned_affine([1e-3; 3], [0.0; 3]), 0u8).unwrap();
        let r = 0.012;
        let s = Primitive::Ellipsoid {
            c: [0.0195; 3],
            r: [r; 3],
        };
        let id = |p: [f64; 3]| p;
        let m = rasterise(&g, &s, &id, &id);
        let v = m.count(true) as f64 * 1e-9;
        let exact = 4.0 / 3.0 * std::f64::consts::PI * r.powi(3);
        assert!((v / exact - 1.0).abs() < 0.02, "{v} vs {exact}");
        // A scaled template map halves the radius in grid space: 1/8 of the volume.
        let half = |p: [f64; 3]| {
            [
                2.0 * p[0] - 0.0195,
                2.0 * p[1] - 0.0195,
                2.0 * p[2] - 0.0195,
            ]
        };
        let inv = |p: [f64; 3]| {
            [
                (p[0] + 0.0195) / 2.0,
                (p[1] + 0.0195) / 2.0,
                (p[2] + 0.0195) / 2.0,
            ]
        };
        let m2 = rasterise(&g, &s, &half, &inv);
        let v2 = m2.count(true) as f64 * 1e-9;
        assert!((v2 / (exact / 8.0) - 1.0).abs() < 0.06, "{v2}");
    }
}
