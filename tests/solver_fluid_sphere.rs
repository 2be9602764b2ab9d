//! Fluid-filled sphere under uniform acceleration (../shared/design/validation.md): a brain
//! sphere (r = 20 mm, the library's Ogden-2 + Prony-3 grey matter, K/G ≈ 26 000 at rest)
//! meshed by the library's mesher, bonded to a rigid container that accelerates uniformly
//! along +y. In the container's frame that is a body force −m_I a ŷ on every node with the
//! exterior nodes held, and the static answer is hydrostatic: p = p0 − ρ a y, the gradient
//! ρ·a along the acceleration and none across it (for a near-incompressible solid with
//! u = 0 on the wall and a gradient body force, u ≈ 0 and p carries the load, whatever the
//! shear modulus). The acceleration ramps over 0.5 ms and is then held; the pressures
//! −tr σ/3 of the elements that do not touch the wall are averaged over 1.0–1.2 ms (the
//! sphere rings about the static state, damped by the bulk viscosity) and fitted by
//! volume-weighted least squares p = p̄ + g · (x − x̄). The fit's gradient must be
//! −ρ a ŷ within 5 % of ρ a (validation.md), for voxel hexahedra (hex8, 4 mm),
//! nodal-pressure tetrahedra (tet4, 4 mm) and quadratic tetrahedra (tet10 at 5 mm, every
//! element quadratic, each formulation), each from the mesher and `from_mesh`. The
//! history of the instantaneous fit is printed (`--nocapture`): linear elements and the
//! composite tet10 follow the ramp, the P2 ones lag and ring ([`headmodel::solver::tet10`]
//! module doc, "Limit under inertial loads").

use headmodel::anatomy::StructureTable;
use headmodel::image::{axis_aligned_affine, LabelVolume, Volume};
use headmodel::material::MaterialLibrary;
use headmodel::mesh::{build_mesh, FaceNodes, MeshMethod, MeshOptions, Solids};
use headmodel::solver::from_mesh::from_mesh;
use headmodel::solver::loads::facet_midsides;
use headmodel::solver::{block, tet4, SolverConfig, Tet10Formulation, VelocityConstraint};
use std::collections::HashSet;

const MM: f64 = 1e-3;
/// Voxels per side (1 mm voxels).
const N: usize = 44;
/// Sphere radius, m.
const R: f64 = 20e-3;
/// Density of the library's brain tissue, kg/m³.
const RHO: f64 = 1040.0;
/// Acceleration of the container, m/s² (about 100 g).
const A: f64 = 1000.0;

/// A sphere of cerebrum grey matter of radius [`R`] centred in an N³ volume of 1 mm voxels.
fn sphere() -> LabelVolume {
    let t = StructureTable::default_table();
    let brain = t.id("cerebrum_grey_matter").unwrap();
    let mut v: LabelVolume =
        Volume::new([N; 3], axis_aligned_affine([MM; 3], [0.0; 3]), 0u8).unwrap();
    let c = (N as f64 - 1.0) / 2.0;
    for k in 0..N {
        for j in 0..N {
            for i in 0..N {
                let r2: f64 = [i, j, k].iter().map(|&x| (x as f64 - c).powi(2)).sum();
                if r2.sqrt() * MM < R {
                    v.set(i, j, k, brain);
                }
            }
        }
    }
    v
}

/// What the fit found: the pressure gradient over ρ a (its y component, whose exact
/// value is −1, and its x, z components, exactly 0), the element count and the rms of
/// the residual about the fitted plane over ρ a R, with the history of ∂p/∂y / (ρ a(t))
/// of the instantaneous fit every 50 µs.
#[derive(Debug)]
struct Fit {
    gradient: [f64; 3],
    elements: usize,
    residual: f64,
    history: Vec<(f64, f64)>,
}

/// Ramp time of the acceleration, s.
const RAMP: f64 = 0.5e-3;
/// Averaging window of the pressures, s.
const WINDOW: (f64, f64) = (1.0e-3, 1.2e-3);

/// Meshes the sphere with `method` at element size `h` (every structure quadratic if
/// `quadratic`, with `tet10`), runs the accelerated container and fits the pressure of the
/// elements that do not touch the wall (a held wall node is a no-slip support: its
/// elements carry a boundary layer of shear, not the hydrostatic state of the interior).
fn accelerated_sphere(method: MeshMethod, h: f64, quadratic: bool, tet10: Tet10Formulation) -> Fit {
    let table = StructureTable::default_table();
    let mut o = MeshOptions::with_element_size(h);
    o.method = method;
    o.membranes = Some(Vec::new());
    if quadratic {
        o.quadratic = vec!["all".into()];
    }
    let (mesh, _) = build_mesh(&sphere(), None, &table, &o).unwrap();
    // The wall: every node of the exterior surface, mid-edge nodes of quadratic faces
    // included.
    let mut wall: Vec<u32> = Vec::new();
    for f in &mesh.exterior {
        match f.nodes {
            FaceNodes::Tri(n) => wall.extend(n),
            FaceNodes::Quad(n) => wall.extend(n),
        }
    }
    if let Solids::Tet10(mixed) = &mesh.solids {
        let mids = facet_midsides(&mesh.exterior, mixed).unwrap();
        assert!(mids.iter().all(|m| m.is_some()), "every facet is quadratic");
        wall.extend(mids.iter().flatten().flatten());
    }
    wall.sort_unstable();
    wall.dedup();
    let on_wall: HashSet<u32> = wall.iter().copied().collect();
    let config = SolverConfig {
        constraints: vec![VelocityConstraint::fixed(wall)],
        bulk_viscosity: Some(Default::default()),
        tet10,
        ..SolverConfig::default()
    };
    let input = from_mesh(&mesh, &MaterialLibrary::default(), &table).unwrap();
    let (model, mut state) = input.into_model(config).unwrap();
    let mass = model.mass().to_vec();
    let mut scratch = model.scratch();
    let ne = model.mesh().solid_count();
    // Interior elements, their centroids and (fit) weights.
    let inner: Vec<usize> = (0..ne)
        .filter(|&e| {
            !model
                .mesh()
                .solid_corners(e)
                .iter()
                .any(|n| on_wall.contains(n))
        })
        .collect();
    let xs: Vec<[f64; 3]> = inner
        .iter()
        .map(|&e| model.mesh().solid_centroid(e))
        .collect();
    let vol: Vec<f64> = inner.iter().map(|&e| solid_volume(&model, e)).collect();
    let pressure = |scratch: &headmodel::solver::Scratch| -> Vec<f64> {
        inner
            .iter()
            .map(|&e| {
                let s = scratch.solid_stress(e);
                -(s[0] + s[1] + s[2]) / 3.0
            })
            .collect()
    };
    let (mut sum, mut count) = (vec![0.0; inner.len()], 0usize);
    let mut history = Vec::new();
    let mut next_sample = 50e-6;
    while state.time() < WINDOW.1 {
        model
            .run(&mut state, &mut scratch, 1, |t, f| {
                let g = A * (t / RAMP).min(1.0);
                for (fi, mi) in f.iter_mut().zip(&mass) {
                    fi[1] -= mi * g;
                }
            })
            .unwrap();
        let t = state.time();
        if t >= next_sample {
            let (g, _) = plane_fit(&xs, &vol, &pressure(&scratch));
            history.push((t, g[1] / (RHO * A * (t / RAMP).min(1.0))));
            next_sample += 50e-6;
        }
        if t > WINDOW.0 {
            for (s, p) in sum.iter_mut().zip(pressure(&scratch)) {
                *s += p;
            }
            count += 1;
        }
    }
    let ps: Vec<f64> = sum.iter().map(|s| s / count as f64).collect();
    let (g, res) = plane_fit(&xs, &vol, &ps);
    Fit {
        gradient: g.map(|c| c / (RHO * A)),
        elements: inner.len(),
        residual: res / (RHO * A * R),
        history,
    }
}

/// Volume-weighted least squares p ≈ p̄ + g · (x − x̄) of values `p` at points `x` with
/// weights `w`: the gradient g (Pa/m) and the rms residual (Pa).
fn plane_fit(x: &[[f64; 3]], w: &[f64], p: &[f64]) -> ([f64; 3], f64) {
    let wt: f64 = w.iter().sum();
    let mean = |f: &dyn Fn(usize) -> f64| (0..x.len()).map(|e| w[e] * f(e)).sum::<f64>() / wt;
    let xbar: [f64; 3] = std::array::from_fn(|c| mean(&|e| x[e][c]));
    let pbar = mean(&|e| p[e]);
    let d = |e: usize, c: usize| x[e][c] - xbar[c];
    let m = nalgebra::Matrix3::from_fn(|r, c| mean(&|e| d(e, r) * d(e, c)));
    let b = nalgebra::Vector3::from_fn(|r, _| mean(&|e| d(e, r) * (p[e] - pbar)));
    let g = m.lu().solve(&b).expect("points span 3-D");
    let res = mean(&|e| {
        let fit = pbar + (0..3).map(|c| g[c] * d(e, c)).sum::<f64>();
        (p[e] - fit).powi(2)
    })
    .sqrt();
    ([g[0], g[1], g[2]], res)
}

/// Reference volume of global solid element `e`: the hexahedron's (its 6 Kuhn tetrahedra
/// on the corners, exact for the mesher's planar-faced hexahedra up to warping) or the
/// tetrahedron's corners (the mesher's tet10 are straight-sided).
fn solid_volume(model: &headmodel::solver::Model, e: usize) -> f64 {
    let m = model.mesh();
    let c = m.solid_corners(e);
    let tet = |k: [usize; 4]| tet4::volume_derivatives(&k.map(|i| m.nodes[c[i] as usize])).1;
    if c.len() == 8 {
        block::KUHN.iter().map(|&k| tet(k)).sum()
    } else {
        tet([0, 1, 2, 3])
    }
}

fn check(name: &str, f: &Fit) {
    let hist: Vec<String> = f
        .history
        .iter()
        .step_by(2)
        .map(|(t, r)| format!("{:.1}:{r:.2}", t * 1e3))
        .collect();
    eprintln!(
        "{name}: {} interior elements, ∇p / ρa = [{:+.4}, {:+.4}, {:+.4}], residual rms \
         {:.4} ρaR; ∂p/∂y / ρa(t) at t (ms): {}",
        f.elements,
        f.gradient[0],
        f.gradient[1],
        f.gradient[2],
        f.residual,
        hist.join(" ")
    );
    assert!(
        (f.gradient[1] + 1.0).abs() < 0.05,
        "{name}: ∂p/∂y = {} ρa, expected −ρa within 5 %",
        f.gradient[1]
    );
    for c in [0, 2] {
        assert!(
            f.gradient[c].abs() < 0.05,
            "{name}: gradient across the acceleration {:?}",
            f.gradient
        );
    }
}

#[test]
fn hex8_sphere_carries_rho_a() {
    let f = accelerated_sphere(MeshMethod::Hex, 4e-3, false, Default::default());
    check("hex8", &f);
    assert!(f.residual < 0.03, "{f:?}");
}

/// Nodal-pressure tetrahedra: the gradient also holds during the ramp from 0.2 ms on (the
/// pressure follows the load within about the acoustic transit, R/c ≈ 14 µs).
#[test]
fn tet4_sphere_carries_rho_a() {
    let f = accelerated_sphere(MeshMethod::Tet, 4e-3, false, Default::default());
    check("tet4", &f);
    assert!(f.residual < 0.01, "{f:?}");
    for &(t, r) in &f.history {
        if t > 0.2e-3 {
            assert!((r + 1.0).abs() < 0.05, "t = {t:e}: {r}");
        }
    }
}

/// Quadratic tetrahedra, the composite formulation with the corner pressure: like the
/// linear elements it
/// follows the ramp from 0.2 ms on, and the linear hydrostatic field is reproduced
/// exactly (no scatter).
#[test]
fn tet10_composite_sphere_carries_rho_a() {
    let f = accelerated_sphere(MeshMethod::Tet, 5e-3, true, Tet10Formulation::Composite);
    check("tet10 composite", &f);
    assert!(f.residual < 0.005, "{f:?}");
    for &(t, r) in &f.history {
        if t > 0.2e-3 {
            assert!((r + 1.0).abs() < 0.05, "t = {t:e}: {r}");
        }
    }
}

/// Quadratic tetrahedra, the default composite with its pressure on all 10 nodes: the
/// same (a linear pressure is in its pressure space too).
#[test]
fn tet10_composite_nodal_sphere_carries_rho_a() {
    let f = accelerated_sphere(
        MeshMethod::Tet,
        5e-3,
        true,
        Tet10Formulation::CompositeNodal,
    );
    check("tet10 composite nodal", &f);
    assert!(f.residual < 0.01, "{f:?}");
    for &(t, r) in &f.history {
        if t > 0.2e-3 {
            assert!((r + 1.0).abs() < 0.05, "t = {t:e}: {r}");
        }
    }
}

/// The P2 quadratic tetrahedra (P2/P0 and P2/P1). Settled, both carry ρ a, the nodal
/// pressure (P2/P1) with about a tenth of the element-pressure (P2/P0) scatter. During
/// and after the ramp both lag and ring (printed history: about 0.6 of ρ a(t) at 0.1 ms):
/// the HRZ lumped inertia m_I a is not a load that a pressure field balances (the
/// consistent load of a uniform body force is −1/20 per corner and 1/5 per mid-edge node
/// of the element's weight, the HRZ one 1/36 and 4/27), so about a third of it goes
/// through the shear stiffness, whose time scale is h / sqrt(G/ρ) (ms for brain tissue).
#[test]
fn tet10_p2_spheres_settle_to_rho_a() {
    let p0 = accelerated_sphere(
        MeshMethod::Tet,
        5e-3,
        true,
        Tet10Formulation::ElementPressure,
    );
    check("tet10 P2/P0", &p0);
    let p1 = accelerated_sphere(MeshMethod::Tet, 5e-3, true, Tet10Formulation::NodalPressure);
    check("tet10 P2/P1", &p1);
    assert!(p1.residual < 0.3 * p0.residual, "{p0:?} {p1:?}");
}
