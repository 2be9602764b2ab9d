//! Four-node (linear) tetrahedron: constant gradients, volume, characteristic length.
//!
//! Node order: VTK / Abaqus C3D4, positive volume when nodes 0, 1, 2 run counter-clockwise
//! seen from node 3. With e_i = x_i − x_0:
//! V = (1/6) e_1 · (e_2 × e_3) (m³), ∂V/∂x_1 = (1/6) e_2 × e_3, ∂V/∂x_2 = (1/6) e_3 × e_1,
//! ∂V/∂x_3 = (1/6) e_1 × e_2, ∂V/∂x_0 = −(∂V/∂x_1 + ∂V/∂x_2 + ∂V/∂x_3) (m²); the
//! shape-function gradients are b_I = (1/V) ∂V/∂x_I (1/m), exact (the element is
//! constant strain).
//!
//! The average-nodal-pressure formulation that keeps the element free of volumetric locking
//! lives in the solver ([`super::explicit`]), since it needs the neighbours.

use crate::geom::{cross, dot};

/// Face node triples (outward by the right-hand rule).
pub const FACES: [[usize; 3]; 4] = [[0, 2, 1], [0, 1, 3], [1, 2, 3], [0, 3, 2]];

/// Volume derivatives ∂V/∂x_I (m²) and volume V (m³) of the tetrahedron `x` (m); V ≤ 0 for
/// an inverted or wrongly ordered element.
#[inline]
pub fn volume_derivatives(x: &[[f64; 3]; 4]) -> ([[f64; 3]; 4], f64) {
    let e = |i: usize| [x[i][0] - x[0][0], x[i][1] - x[0][1], x[i][2] - x[0][2]];
    let (e1, e2, e3) = (e(1), e(2), e(3));
    let s = 1.0 / 6.0;
    let d1 = cross(e2, e3).map(|c| c * s);
    let d2 = cross(e3, e1).map(|c| c * s);
    let d3 = cross(e1, e2).map(|c| c * s);
    let d0 = [
        -(d1[0] + d2[0] + d3[0]),
        -(d1[1] + d2[1] + d3[1]),
        -(d1[2] + d2[2] + d3[2]),
    ];
    let v = dot(e1, d1);
    ([d0, d1, d2, d3], v)
}

/// Characteristic length L = 3V / (largest face area) (m): the smallest altitude.
pub fn characteristic_length(x: &[[f64; 3]; 4], volume: f64) -> f64 {
    let mut amax: f64 = 0.0;
    for f in &FACES {
        let a = [
            x[f[1]][0] - x[f[0]][0],
            x[f[1]][1] - x[f[0]][1],
            x[f[1]][2] - x[f[0]][2],
        ];
        let b = [
            x[f[2]][0] - x[f[0]][0],
            x[f[2]][1] - x[f[0]][1],
            x[f[2]][2] - x[f[0]][2],
        ];
        let c = cross(a, b);
        amax = amax.max(0.5 * dot(c, c).sqrt());
    }
    3.0 * volume / amax
}

#[cfg(test)]
// Index loops mirror the tensor notation of the checks.
#[allow(clippy::needless_range_loop)]
mod tests {
    use super::*;

    #[test]
    fn unit_tet() {
        let x = [
            [0.0, 0.0, 0.0],
            [1.0, 0.0, 0.0],
            [0.0, 1.0, 0.0],
            [0.0, 0.0, 1.0],
        ];
        let (d, v) = volume_derivatives(&x);
        assert!((v - 1.0 / 6.0).abs() < 1e-15);
        // b_1 = (1,0,0), b_2 = (0,1,0), b_3 = (0,0,1), b_0 = −(1,1,1).
        let want = [
            [-1.0, -1.0, -1.0],
            [1.0, 0.0, 0.0],
            [0.0, 1.0, 0.0],
            [0.0, 0.0, 1.0],
        ];
        for i in 0..4 {
            for k in 0..3 {
                assert!((d[i][k] / v - want[i][k]).abs() < 1e-14);
            }
        }
        // Largest face: the slanted one, area √3/2 → L = 3(1/6)/(√3/2) = 1/√3.
        assert!((characteristic_length(&x, v) - 1.0 / 3f64.sqrt()).abs() < 1e-14);
    }

    #[test]
    fn gradients_reproduce_linear_fields() {
        let x = [
            [0.1, 0.2, -0.1],
            [1.3, 0.1, 0.2],
            [0.2, 1.1, 0.05],
            [0.3, 0.4, 0.9],
        ];
        let (d, v) = volume_derivatives(&x);
        assert!(v > 0.0);
        for k in 0..3 {
            for l in 0..3 {
                let m: f64 = (0..4).map(|i| x[i][k] * d[i][l] / v).sum();
                assert!((m - if k == l { 1.0 } else { 0.0 }).abs() < 1e-13);
            }
        }
    }
}
