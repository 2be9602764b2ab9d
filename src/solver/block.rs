//! Structured block meshes (tests, benchmarks, verification problems): an nx × ny × nz
//! grid of cells of a box, as hexahedra or as six Kuhn tetrahedra per cell (all cells split
//! along the same diagonal, so the triangulation is conforming).

/// Node index of grid point (i, j, k) in a block of `n` = [nx, ny, nz] cells (x fastest):
/// i + (nx + 1)(j + (ny + 1) k).
pub fn node_index(n: [usize; 3], i: usize, j: usize, k: usize) -> u32 {
    (i + (n[0] + 1) * (j + (n[1] + 1) * k)) as u32
}

/// Grid-point coordinates (m) of a block of `n` cells spanning [0, size] (m), x fastest.
pub fn nodes(n: [usize; 3], size: [f64; 3]) -> Vec<[f64; 3]> {
    let mut out = Vec::with_capacity((n[0] + 1) * (n[1] + 1) * (n[2] + 1));
    for k in 0..=n[2] {
        for j in 0..=n[1] {
            for i in 0..=n[0] {
                out.push([
                    size[0] * i as f64 / n[0] as f64,
                    size[1] * j as f64 / n[1] as f64,
                    size[2] * k as f64 / n[2] as f64,
                ]);
            }
        }
    }
    out
}

fn cell(n: [usize; 3], i: usize, j: usize, k: usize) -> [u32; 8] {
    [
        node_index(n, i, j, k),
        node_index(n, i + 1, j, k),
        node_index(n, i + 1, j + 1, k),
        node_index(n, i, j + 1, k),
        node_index(n, i, j, k + 1),
        node_index(n, i + 1, j, k + 1),
        node_index(n, i + 1, j + 1, k + 1),
        node_index(n, i, j + 1, k + 1),
    ]
}

/// Hexahedra (VTK order) of a block of `n` cells, cell (i, j, k) at index i + nx(j + ny k).
pub fn hexahedra(n: [usize; 3]) -> Vec<[u32; 8]> {
    let mut out = Vec::with_capacity(n[0] * n[1] * n[2]);
    for k in 0..n[2] {
        for j in 0..n[1] {
            for i in 0..n[0] {
                out.push(cell(n, i, j, k));
            }
        }
    }
    out
}

/// The six Kuhn tetrahedra of a hexahedral cell (corner indices in VTK hex order), all
/// sharing the diagonal 0–6, each positively oriented.
pub const KUHN: [[usize; 4]; 6] = [
    [0, 1, 2, 6],
    [0, 2, 3, 6],
    [0, 3, 7, 6],
    [0, 7, 4, 6],
    [0, 4, 5, 6],
    [0, 5, 1, 6],
];

/// Tetrahedra of a block of `n` cells, six per cell ([`KUHN`]), cell by cell.
pub fn tetrahedra(n: [usize; 3]) -> Vec<[u32; 4]> {
    let mut out = Vec::with_capacity(6 * n[0] * n[1] * n[2]);
    for h in hexahedra(n) {
        for t in &KUHN {
            out.push([h[t[0]], h[t[1]], h[t[2]], h[t[3]]]);
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::solver::{hex8, tet4};

    #[test]
    fn block_volumes_add_up() {
        let n = [3, 2, 4];
        let size = [0.3, 0.2, 0.1];
        let x = nodes(n, size);
        assert_eq!(x.len(), 4 * 3 * 5);
        let hv: f64 = hexahedra(n)
            .iter()
            .map(|h| hex8::volume_derivatives(&h.map(|i| x[i as usize])).1)
            .sum();
        let tv: f64 = tetrahedra(n)
            .iter()
            .map(|t| {
                let v = tet4::volume_derivatives(&t.map(|i| x[i as usize])).1;
                assert!(v > 0.0);
                v
            })
            .sum();
        assert!((hv - 0.006).abs() < 1e-15);
        assert!((tv - 0.006).abs() < 1e-15);
    }
}
