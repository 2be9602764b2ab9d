//! The default head: built from public anatomy by the image toolkit (paper §2.1.2–2.1.3).
//!
//! Inputs (exported by `tools/export_inputs.py` into `build/inputs/`):
//! * `mni_t1.nii.gz`, `mni_gm.nii.gz`, `mni_wm.nii.gz` — ICBM 2009a symmetric MNI152 T1 and
//!   grey/white-matter probability maps (1 mm, skull-stripped, uint8 0–255);
//! * `scalp.stl`, `inner_skull.stl` — fsaverage scalp and inner-skull BEM surfaces (mm, MNI).
//!
//! Every structure is derived by a documented rule (see `docs/default-head.md`): from the
//! atlas (brain tissue, cerebrum/cerebellum, ventricles, CSF), from the surfaces (scalp,
//! skin, skull tables and diploë by distance from the inner skull), or as an anatomical
//! primitive at template (MNI) coordinates. The head is built in template space and then
//! optionally scaled anisotropically about the MNI origin by `S = diag(sx, sy, sz)`: every
//! template point q lands at p = S·q; layer thicknesses (skin, skull tables) are applied
//! in the scaled (real) space.
//!
//! The build also returns the *compartment* volume (0 outside the intracranial space,
//! 1 supratentorial left, 2 supratentorial right, 3 infratentorial): the falx and the
//! tentorium are the interfaces between compartments, not voxel sheets.

use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use nalgebra::Matrix4;

use super::primitives::{rasterise, Primitive};
use super::structures::StructureTable;
use crate::image::ops::{self, Connectivity};
use crate::image::{
    axis_aligned_affine, read_grey, read_stl, voxelise, GreyVolume, ImageError, LabelVolume, Mask,
    StlUnits, Transform, TriMesh, Volume,
};

/// One millimetre in metres.
const MM: f64 = 1e-3;

/// Errors of the default-head build.
#[derive(Debug, thiserror::Error)]
pub enum HeadError {
    /// An input could not be read or is unusable.
    #[error("default-head input {path}: {source}")]
    Input {
        /// The input file.
        path: PathBuf,
        /// What went wrong.
        source: ImageError,
    },
    /// An input directory lacks a file.
    #[error("default-head input directory {dir}: missing {file} (run `.venv/bin/python tools/export_inputs.py {dir}`)")]
    Missing {
        /// The directory.
        dir: PathBuf,
        /// The missing file.
        file: String,
    },
    /// An image operation failed.
    #[error("default-head stage {stage}: {source}")]
    Image {
        /// The stage.
        stage: &'static str,
        /// The error.
        source: ImageError,
    },
    /// A build option is invalid.
    #[error("default-head option {name}: {reason}")]
    Option {
        /// The option.
        name: &'static str,
        /// Why it is invalid.
        reason: String,
    },
}

/// The public inputs of the default head.
#[derive(Clone, Debug)]
pub struct HeadInputs {
    /// MNI152 2009a T1 (0–255).
    pub t1: GreyVolume,
    /// Grey-matter probability (0–255).
    pub gm: GreyVolume,
    /// White-matter probability (0–255).
    pub wm: GreyVolume,
    /// fsaverage scalp, template metres.
    pub scalp: TriMesh,
    /// fsaverage inner skull, template metres.
    pub inner_skull: TriMesh,
}

impl HeadInputs {
    /// Read the five inputs from `dir` (as written by `tools/export_inputs.py`).
    pub fn load(dir: &Path) -> Result<Self, HeadError> {
        let file = |name: &str| -> Result<PathBuf, HeadError> {
            let p = dir.join(name);
            if p.is_file() {
                Ok(p)
            } else {
                Err(HeadError::Missing {
                    dir: dir.to_path_buf(),
                    file: name.to_string(),
                })
            }
        };
        let grey = |name: &str| -> Result<GreyVolume, HeadError> {
            let p = file(name)?;
            read_grey(&p).map_err(|source| HeadError::Input { path: p, source })
        };
        let mesh = |name: &str| -> Result<TriMesh, HeadError> {
            let p = file(name)?;
            let m = read_stl(&p).map_err(|source| HeadError::Input {
                path: p.clone(),
                source,
            })?;
            let m = m
                .transformed(&Transform::identity(StlUnits::Millimetre))
                .map_err(|source| HeadError::Input {
                    path: p.clone(),
                    source,
                })?;
            m.check_closed().map_err(|e| HeadError::Input {
                path: p.clone(),
                source: ImageError::Stl {
                    path: p.clone(),
                    reason: e.to_string(),
                },
            })?;
            Ok(m)
        };
        Ok(Self {
            t1: grey("mni_t1.nii.gz")?,
            gm: grey("mni_gm.nii.gz")?,
            wm: grey("mni_wm.nii.gz")?,
            scalp: mesh("scalp.stl")?,
            inner_skull: mesh("inner_skull.stl")?,
        })
    }
}

/// Options of the default-head build.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct HeadOptions {
    /// Anisotropic scale factors (x, y, z) applied about the MNI origin. `[1, 1, 1]` keeps
    /// the template's size; see [`HeadOptions::scale_to`] for scaling to target dimensions.
    pub scale: [f64; 3],
    /// Skin thickness, m (real space).
    pub skin_thickness: f64,
    /// Skull thickness (inner table + diploë + outer table), m (real space).
    pub skull_thickness: f64,
    /// Thickness of each skull table, m (real space).
    pub table_thickness: f64,
}

/// Head length of the unscaled template head (fsaverage scalp), m, as `inspect` measures it.
pub const TEMPLATE_LENGTH: f64 = 0.210;
/// Head breadth of the unscaled template head, m, as `inspect` measures it.
pub const TEMPLATE_BREADTH: f64 = 0.169;
/// Target head length of the default head, m: a 50th-percentile adult male (the paper's
/// volunteer was within 1.5 % of the 50th-percentile male in stature and weight);
/// anthropometric surveys of adult men (e.g. ANSUR II) put the mean near 197 mm.
pub const TARGET_LENGTH: f64 = 0.197;
/// Target head breadth of the default head, m (50th-percentile adult male, ≈ 155 mm).
pub const TARGET_BREADTH: f64 = 0.155;

impl Default for HeadOptions {
    /// The default head: the template scaled to a 50th-percentile male's head length and
    /// breadth ([`TARGET_LENGTH`], [`TARGET_BREADTH`]; height by the geometric mean of the
    /// two factors, see [`HeadOptions::scale_to`]), skin 2 mm, skull 6.5 mm with 1.7 mm
    /// tables. The MNI template itself is larger than an average head (length 210 mm,
    /// breadth 169 mm, intracranial volume 2.19 L); `scale: [1, 1, 1]` keeps its size.
    fn default() -> Self {
        Self {
            scale: Self::scale_to(
                TEMPLATE_LENGTH,
                TEMPLATE_BREADTH,
                TARGET_LENGTH,
                TARGET_BREADTH,
            ),
            skin_thickness: 2.0 * MM,
            skull_thickness: 6.5 * MM,
            table_thickness: 1.7 * MM,
        }
    }
}

impl HeadOptions {
    /// Scale factors that give head length `length` (y extent) and breadth `breadth`
    /// (x extent) given the unscaled head's `length0`, `breadth0`; height scales by the
    /// geometric mean of the two factors.
    pub fn scale_to(length0: f64, breadth0: f64, length: f64, breadth: f64) -> [f64; 3] {
        let sy = length / length0;
        let sx = breadth / breadth0;
        [sx, sy, (sx * sy).sqrt()]
    }

    fn validate(&self) -> Result<(), HeadError> {
        if !self
            .scale
            .iter()
            .all(|s| s.is_finite() && (0.5..=2.0).contains(s))
        {
            return Err(HeadError::Option {
                name: "scale",
                reason: format!("{:?} must be three factors in [0.5, 2]", self.scale),
            });
        }
        for (name, v, lo, hi) in [
            ("skin_thickness", self.skin_thickness, 0.5 * MM, 6.0 * MM),
            ("skull_thickness", self.skull_thickness, 2.0 * MM, 15.0 * MM),
            ("table_thickness", self.table_thickness, 0.5 * MM, 5.0 * MM),
        ] {
            if !(lo..=hi).contains(&v) {
                return Err(HeadError::Option {
                    name,
                    reason: format!(
                        "{:.2} mm is outside [{:.1}, {:.1}] mm",
                        v / MM,
                        lo / MM,
                        hi / MM
                    ),
                });
            }
        }
        if 2.0 * self.table_thickness > self.skull_thickness {
            return Err(HeadError::Option {
                name: "table_thickness",
                reason: "two tables are thicker than the skull".into(),
            });
        }
        Ok(())
    }
}

/// The built head.
#[derive(Clone, Debug)]
pub struct BuiltHead {
    /// 1 mm label volume, ids of the structure table.
    pub labels: LabelVolume,
    /// Compartments: 0 outside, 1 supratentorial left, 2 supratentorial right,
    /// 3 infratentorial.
    pub compartments: LabelVolume,
    /// Wall-clock time of each stage.
    pub timings: Vec<(&'static str, Duration)>,
}

/// Structure ids (Table 1 numbers), checked against the shipped table by a test.
mod id {
    pub const SKIN: u8 = 1;
    pub const MUSCLE: u8 = 2;
    pub const SOFT: u8 = 3;
    pub const TABLE: u8 = 4;
    pub const DIPLOE: u8 = 5;
    pub const MANDIBLE: u8 = 6;
    pub const VERTEBRA: u8 = 7;
    pub const DISC: u8 = 8;
    pub const CSF: u8 = 9;
    pub const FRONTAL_SINUS: u8 = 10;
    pub const MAXILLARY_SINUS: u8 = 11;
    pub const CEREBRUM_GM: u8 = 12;
    pub const CEREBELLUM_GM: u8 = 13;
    pub const CEREBRUM_WM: u8 = 14;
    pub const CEREBELLUM_WM: u8 = 15;
    pub const EYE: u8 = 18;
    pub const OPTIC: u8 = 19;
    pub const MEDULLA: u8 = 20;
    pub const MIDBRAIN: u8 = 21;
    pub const PONS: u8 = 22;
    pub const CORD: u8 = 23;
    pub const LAT_VENT_R: u8 = 24;
    pub const LAT_VENT_L: u8 = 25;
    pub const THIRD_VENT: u8 = 26;
    pub const FOURTH_VENT: u8 = 27;
    pub const AQUEDUCT: u8 = 28;
    pub const MONRO: u8 = 29;
    pub const VENOUS: u8 = 30;
}

/// Template-space (MNI, mm) point → metres.
fn mm(p: [f64; 3]) -> [f64; 3] {
    [p[0] * MM, p[1] * MM, p[2] * MM]
}

/// The tentorium's first-guess height (template mm) above column (x, y): a tent with its
/// ridge on the midline, falling 0.4 mm per mm laterally and 0.2 mm per mm posteriorly
/// from −5 mm at y = −60 mm (read off the template's coronal and sagittal sections).
fn tentorium_guess_mm(x: f64, y: f64) -> f64 {
    -5.0 - 0.4 * x.abs() + 0.2 * (y + 60.0)
}

/// The petrous ridge (template mm): the posterior fossa lies behind y < −25 − 0.45·|x|.
fn petrous_ridge_mm(x: f64) -> f64 {
    -25.0 - 0.45 * x.abs()
}

struct Stages {
    timings: Vec<(&'static str, Duration)>,
    t: Instant,
}

impl Stages {
    fn lap(&mut self, name: &'static str) {
        let now = Instant::now();
        self.timings.push((name, now - self.t));
        self.t = now;
    }
}

/// Build the default head from `inputs` with `opts`.
pub fn build_default_head(inputs: &HeadInputs, opts: &HeadOptions) -> Result<BuiltHead, HeadError> {
    opts.validate()?;
    let img = |stage: &'static str| move |source: ImageError| HeadError::Image { stage, source };
    let mut st = Stages {
        timings: Vec::new(),
        t: Instant::now(),
    };
    let s = opts.scale;
    let to_template = move |p: [f64; 3]| [p[0] / s[0], p[1] / s[1], p[2] / s[2]];
    let to_grid = move |q: [f64; 3]| [q[0] * s[0], q[1] * s[1], q[2] * s[2]];
    let scale_t = Transform::identity(StlUnits::Metre).with_scale(s);

    // --- Grid: the scaled scalp's bounding box plus 3 mm, on whole millimetres.
    let scalp = inputs.scalp.transformed(&scale_t).map_err(img("grid"))?;
    let inner = inputs
        .inner_skull
        .transformed(&scale_t)
        .map_err(img("grid"))?;
    let (lo, hi) = scalp.bounding_box().ok_or_else(|| HeadError::Option {
        name: "scalp",
        reason: "the scalp surface is empty".into(),
    })?;
    let mut origin = [0.0; 3];
    let mut dims = [0usize; 3];
    for a in 0..3 {
        let l = (lo[a] / MM - 3.0).floor();
        let h = (hi[a] / MM + 3.0).ceil();
        origin[a] = l * MM;
        dims[a] = (h - l) as usize + 1;
    }
    let affine: Matrix4<f64> = axis_aligned_affine([MM; 3], origin);
    let grid = Volume::new(dims, affine, 0u8).map_err(img("grid"))?;
    st.lap("grid");

    // --- Surfaces: head and intracranial volume.
    let head = voxelise(&scalp, &grid).map_err(img("voxelise scalp"))?;
    let head = ops::fill_cavities(&ops::keep_largest_component(&head, Connectivity::Six));
    let icv = voxelise(&inner, &grid).map_err(img("voxelise inner skull"))?;
    let icv = ops::intersection(&icv, &head).map_err(img("voxelise inner skull"))?;
    st.lap("voxelise surfaces");

    // --- Atlas maps sampled at the template position of every voxel centre.
    // Grid voxel → template voxel of `v` is one affine map: A_v⁻¹ · S⁻¹ · A_grid.
    let sample = |v: &GreyVolume| -> Result<GreyVolume, HeadError> {
        let inv_v = v.affine().try_inverse().ok_or_else(|| HeadError::Option {
            name: "atlas affine",
            reason: "singular".into(),
        })?;
        let s_inv = Matrix4::from_diagonal(&nalgebra::Vector4::new(
            1.0 / s[0],
            1.0 / s[1],
            1.0 / s[2],
            1.0,
        ));
        let m = inv_v * s_inv * grid.affine();
        let mut out = grid.like(0.0f32);
        for (n, o) in out.data_mut().iter_mut().enumerate() {
            let [i, j, k] = grid.coords(n);
            let c = m * nalgebra::Vector4::new(i as f64, j as f64, k as f64, 1.0);
            *o = trilinear(v, [c[0], c[1], c[2]]) / 255.0;
        }
        Ok(out)
    };
    let gm = sample(&inputs.gm)?;
    let wm = sample(&inputs.wm)?;
    st.lap("sample atlas");

    // --- Brain tissue: GM + WM probability ≥ 0.5 inside the inner skull, one component.
    let mut tissue = icv.like(false);
    for (n, t) in tissue.data_mut().iter_mut().enumerate() {
        *t = icv.data()[n] && gm.data()[n] + wm.data()[n] >= 0.5;
    }
    let tissue = ops::keep_largest_component(&tissue, Connectivity::Six);
    st.lap("brain tissue");

    // --- Tentorium height field, snapped to the low-tissue gap between cerebrum and
    // cerebellum: per column, the z within ±10 mm of the guess that minimises the
    // tissue probability smoothed with σ = 1.5 mm; then a 2-D mean over 11×11 mm, twice.
    let mut prob = gm.clone();
    for (p, w) in prob.data_mut().iter_mut().zip(wm.data()) {
        *p += *w;
    }
    let prob = ops::gaussian(&prob, 1.5 * MM).map_err(img("tentorium"))?;
    let [nx, ny, nz] = dims;
    let mut tent = vec![f64::NAN; nx * ny]; // grid-space z (m) of the tentorium per column
    for j in 0..ny {
        for i in 0..nx {
            let p = grid.voxel_to_world([i as f64, j as f64, 0.0]);
            let q = to_template(p);
            let guess = tentorium_guess_mm(q[0] / MM, q[1] / MM);
            let mut best = (f32::INFINITY, f64::INFINITY, guess);
            let mut zt = guess - 10.0;
            while zt <= guess + 10.0 {
                let zg = zt * MM * s[2];
                let k = ((zg - origin[2]) / MM).round();
                if k >= 0.0 && (k as usize) < nz {
                    let v = prob.at(i, j, k as usize);
                    let off = (zt - guess).abs();
                    if v < best.0 - 1e-4 || (v <= best.0 + 1e-4 && off < best.1) {
                        best = (v, off, zt);
                    }
                }
                zt += 1.0;
            }
            tent[i + nx * j] = best.2 * MM * s[2];
        }
    }
    for _ in 0..2 {
        tent = box_mean_2d(&tent, nx, ny, 5);
    }
    st.lap("tentorium");

    // --- Compartments.
    let mut comp = grid.like(0u8);
    for k in 0..nz {
        for j in 0..ny {
            for i in 0..nx {
                if !icv.at(i, j, k) {
                    continue;
                }
                let p = grid.voxel_to_world([i as f64, j as f64, k as f64]);
                let q = to_template(p);
                let infra = p[2] < tent[i + nx * j] && q[1] / MM < petrous_ridge_mm(q[0] / MM);
                let c = if infra {
                    3
                } else if q[0] < 0.0 {
                    1
                } else {
                    2
                };
                comp.set(i, j, k, c);
            }
        }
    }
    st.lap("compartments");

    let prim = |p: &Primitive| rasterise(&grid, p, &to_template, &to_grid);
    // Template-space position (mm) of voxel n's centre.
    let template_mm = |n: usize| -> [f64; 3] {
        let [i, j, k] = grid.coords(n);
        let q = to_template(grid.voxel_to_world([i as f64, j as f64, k as f64]));
        [q[0] / MM, q[1] / MM, q[2] / MM]
    };

    // --- Brain stem: a tube along the template's brain-stem axis.
    let brainstem_tube = Primitive::Tube {
        points: vec![
            mm([0.0, -24.0, -2.0]),
            mm([0.0, -26.0, -15.0]),
            mm([0.0, -23.0, -30.0]),
            mm([0.0, -33.0, -45.0]),
            mm([0.0, -41.0, -60.0]),
            mm([0.0, -45.0, -80.0]),
        ],
        radii: vec![
            11.0 * MM,
            12.0 * MM,
            14.5 * MM,
            10.0 * MM,
            8.5 * MM,
            8.0 * MM,
        ],
    };
    let stem = prim(&brainstem_tube);

    // --- Labels: brain.
    let mut labels = grid.like(0u8);
    for n in 0..labels.len() {
        if !tissue.data()[n] {
            continue;
        }
        let z = template_mm(n)[2];
        let white = wm.data()[n] >= gm.data()[n];
        labels.data_mut()[n] = if stem.data()[n] && z <= -2.0 {
            if z > -18.0 {
                id::MIDBRAIN
            } else if z > -42.0 {
                id::PONS
            } else {
                id::MEDULLA
            }
        } else if comp.data()[n] == 3 {
            if white {
                id::CEREBELLUM_WM
            } else {
                id::CEREBELLUM_GM
            }
        } else if white {
            id::CEREBRUM_WM
        } else {
            id::CEREBRUM_GM
        };
    }
    st.lap("brain labels");

    // --- CSF and ventricles. The non-tissue intracranial space is CSF. Ventricular CSF:
    // * lateral ventricles: non-tissue voxels enclosed by tissue (after a 1.5 mm closing),
    //   in the 6-connected components that contain one of the seed points below (left or
    //   right by the sign of x);
    // * third ventricle: non-tissue voxels of the midline slit |x| ≤ 3 mm,
    //   y ∈ [−28, 0] mm, z ∈ [−10, 10] mm;
    // * fourth ventricle: non-tissue infratentorial voxels with |x| ≤ 12 mm,
    //   y ∈ [−52, −35] mm, z ∈ [−45, −20] mm, plus enclosed infratentorial components.
    let closed = ops::close(&tissue, 1.5 * MM).map_err(img("ventricles"))?;
    let enclosed = ops::fill_cavities(&closed);
    let mut cand = grid.like(false);
    for n in 0..cand.len() {
        cand.data_mut()[n] = enclosed.data()[n] && icv.data()[n] && !tissue.data()[n];
    }
    let (comps, _) = ops::label_components(&cand, Connectivity::Six);
    let mut keep = std::collections::BTreeSet::new();
    let seeds = [
        [12.0, 10.0, 15.0],
        [18.0, -15.0, 25.0],
        [25.0, -40.0, 15.0],
        [0.0, -45.0, -32.0],
    ];
    for seed in seeds {
        for sx in [-1.0, 1.0] {
            let q = mm([seed[0] * sx, seed[1], seed[2]]);
            let v = grid.world_to_voxel(to_grid(q));
            // The first candidate voxel within 3 mm of the seed, in scan order.
            'search: for dk in -3i64..=3 {
                for dj in -3i64..=3 {
                    for di in -3i64..=3 {
                        let (i, j, k) = (
                            v[0].round() as i64 + di,
                            v[1].round() as i64 + dj,
                            v[2].round() as i64 + dk,
                        );
                        if !grid.contains(i as isize, j as isize, k as isize) {
                            continue;
                        }
                        let c = comps.at(i as usize, j as usize, k as usize);
                        if c > 0 {
                            keep.insert(c);
                            break 'search;
                        }
                    }
                }
            }
        }
    }
    for n in 0..labels.len() {
        if !icv.data()[n] || tissue.data()[n] {
            continue;
        }
        let [x, y, z] = template_mm(n);
        let seeded = keep.contains(&comps.data()[n]);
        let third = x.abs() <= 3.0 && (-28.0..=0.0).contains(&y) && (-10.0..=10.0).contains(&z);
        let fourth_box =
            x.abs() <= 12.0 && (-52.0..=-35.0).contains(&y) && (-45.0..=-20.0).contains(&z);
        labels.data_mut()[n] = if comp.data()[n] == 3 && (fourth_box || seeded) {
            id::FOURTH_VENT
        } else if third {
            id::THIRD_VENT
        } else if seeded && comp.data()[n] != 3 {
            if x < 0.0 {
                id::LAT_VENT_L
            } else {
                id::LAT_VENT_R
            }
        } else {
            id::CSF
        };
    }
    let intracranial = |c: u8| icv_label(c);
    let monro = Primitive::Tube {
        points: vec![
            mm([-7.0, 3.0, 13.0]),
            mm([0.0, 0.0, 7.0]),
            mm([7.0, 3.0, 13.0]),
        ],
        radii: vec![1.5 * MM; 3],
    };
    ops::paint(&mut labels, &prim(&monro), id::MONRO, intracranial).map_err(img("ventricles"))?;
    let aqueduct = Primitive::Tube {
        points: vec![
            mm([0.0, -30.0, -6.0]),
            mm([0.0, -34.0, -16.0]),
            mm([0.0, -38.0, -26.0]),
        ],
        radii: vec![1.2 * MM; 3],
    };
    ops::paint(&mut labels, &prim(&aqueduct), id::AQUEDUCT, intracranial)
        .map_err(img("ventricles"))?;
    st.lap("csf and ventricles");

    // --- Distances for layering (real space).
    let not_head = ops::invert(&head);
    let depth = ops::edt(&not_head); // inside the head: distance to the outside
    let from_icv = ops::edt(&icv); // outside the icv: distance to it
    st.lap("distance fields");

    // --- Venous sinuses: superior sagittal (midline, within 6 mm of the inner skull,
    // above z = −10 mm), straight (midline along the tentorium, y ∈ [−95, −50] mm) and
    // transverse (within 6 mm of the inner skull along the tentorium, y < −70 mm).
    let inv_icv = ops::invert(&icv);
    let to_bone = ops::edt(&inv_icv); // inside the icv: distance to the inner skull
    let mut sinus = grid.like(false);
    for n in 0..sinus.len() {
        if !icv.data()[n] {
            continue;
        }
        let [i, j, k] = sinus.coords(n);
        let p = grid.voxel_to_world([i as f64, j as f64, k as f64]);
        let [x, y, z] = template_mm(n);
        let d = to_bone.data()[n] as f64;
        let dz_tent = (p[2] - tent[i + nx * j]).abs();
        let sss = x.abs() <= 4.0 && d <= 6.0 * MM && z > -10.0 && y > -105.0;
        let straight = x.abs() <= 3.0 && dz_tent <= 3.0 * MM && (-95.0..=-50.0).contains(&y);
        let transverse = d <= 6.0 * MM && dz_tent <= 4.0 * MM && y < -70.0;
        sinus.data_mut()[n] = sss || straight || transverse;
    }
    ops::paint(&mut labels, &sinus, id::VENOUS, |c| {
        c == id::CSF || c == id::CEREBRUM_GM || c == id::CEREBELLUM_GM
    })
    .map_err(img("venous sinuses"))?;
    st.lap("venous sinuses");

    // --- Extracranial tissue: skull shell by distance from the inner skull (leaving at
    // least the skin plus 1.5 mm of soft tissue under the scalp), soft tissue elsewhere.
    let min_depth = (opts.skin_thickness + 1.5 * MM) as f32;
    let mut skull = grid.like(false);
    for n in 0..labels.len() {
        if head.data()[n] && !icv.data()[n] {
            let sk =
                from_icv.data()[n] <= opts.skull_thickness as f32 && depth.data()[n] > min_depth;
            skull.data_mut()[n] = sk;
            labels.data_mut()[n] = id::SOFT;
        }
    }
    // Foramen magnum: the spinal canal passes through the skull base.
    let canal_axis = vec![
        mm([0.0, -42.0, -58.0]),
        mm([0.0, -44.0, -80.0]),
        mm([0.0, -40.0, -110.0]),
        mm([0.0, -33.0, -175.0]),
    ];
    let canal = prim(&Primitive::Tube {
        points: canal_axis.clone(),
        radii: vec![8.5 * MM; 4],
    });
    for n in 0..skull.len() {
        if canal.data()[n] && !icv.data()[n] {
            skull.data_mut()[n] = false;
        }
    }
    let not_skull_outside = {
        let mut m = grid.like(false);
        for n in 0..m.len() {
            m.data_mut()[n] = !skull.data()[n] && !icv.data()[n];
        }
        m
    };
    let to_outer = ops::edt(&not_skull_outside);
    let table = opts.table_thickness as f32;
    for n in 0..labels.len() {
        if skull.data()[n] {
            let inner_t = from_icv.data()[n] <= table;
            let outer_t = to_outer.data()[n] <= table;
            labels.data_mut()[n] = if inner_t || outer_t {
                id::TABLE
            } else {
                id::DIPLOE
            };
        }
    }
    st.lap("skull");

    // --- Spine: canal CSF, cord, vertebrae (C1 ring; C2–C5 bodies + arches) and discs.
    let extracranial_soft = |c: u8| c == id::SOFT || c == id::MUSCLE;
    let paint_soft = |labels: &mut LabelVolume, m: &Mask, id: u8| {
        ops::paint(labels, m, id, extracranial_soft).map_err(img("spine"))
    };
    ops::paint(&mut labels, &canal, id::CSF, |c| {
        c == id::SOFT || c == id::TABLE || c == id::DIPLOE
    })
    .map_err(img("spine"))?;
    let cord = prim(&Primitive::Tube {
        points: canal_axis.clone(),
        radii: vec![5.5 * MM; 4],
    });
    ops::paint(&mut labels, &cord, id::CORD, |c| c == id::CSF).map_err(img("spine"))?;
    let axis_y = |z: f64| -> f64 {
        // y of the canal axis at template height z (mm), piecewise linear.
        let pts = [
            (-58.0, -42.0),
            (-80.0, -44.0),
            (-110.0, -40.0),
            (-175.0, -33.0),
        ];
        for w in pts.windows(2) {
            let ((z0, y0), (z1, y1)) = (w[0], w[1]);
            if z <= z0 && z >= z1 {
                return y0 + (z - z0) / (z1 - z0) * (y1 - y0);
            }
        }
        if z > pts[0].0 {
            pts[0].1
        } else {
            pts[3].1
        }
    };
    // Levels (template z, mm): vertebra [top, bottom], with a disc below each from C2 on.
    let levels: [(f64, f64, bool); 5] = [
        (-78.0, -86.0, false), // C1 (atlas): ring only
        (-88.0, -105.0, true), // C2
        (-110.0, -124.0, true),
        (-129.0, -143.0, true),
        (-148.0, -162.0, true),
    ];
    for (n, &(top, bot, body)) in levels.iter().enumerate() {
        let zc = 0.5 * (top + bot);
        let yc = axis_y(zc);
        let ring = Primitive::Tube {
            points: vec![mm([0.0, yc, top]), mm([0.0, yc, bot])],
            radii: vec![13.0 * MM; 2],
        };
        let mut v = prim(&ring);
        if body {
            let b = prim(&Primitive::Tube {
                points: vec![mm([0.0, yc + 17.0, top]), mm([0.0, yc + 17.0, bot])],
                radii: vec![8.0 * MM; 2],
            });
            v = ops::union(&v, &b).map_err(img("spine"))?;
        }
        paint_soft(&mut labels, &v, id::VERTEBRA)?;
        if body && n + 1 < levels.len() {
            let next_top = levels[n + 1].0;
            let disc = prim(&Primitive::Tube {
                points: vec![
                    mm([0.0, yc + 17.0, bot]),
                    mm([0.0, axis_y(next_top) + 17.0, next_top]),
                ],
                radii: vec![8.0 * MM; 2],
            });
            paint_soft(&mut labels, &disc, id::DISC)?;
        }
    }
    st.lap("spine");

    // --- Face: eyes, optic nerves, sinuses, mandible (template coordinates, mm).
    for sx in [-1.0, 1.0] {
        let eye = prim(&Primitive::Ellipsoid {
            c: mm([32.0 * sx, 56.0, -44.0]),
            r: [12.0 * MM; 3],
        });
        ops::paint(&mut labels, &eye, id::EYE, |c| {
            c == id::SOFT || c == id::TABLE || c == id::DIPLOE
        })
        .map_err(img("eyes"))?;
        let nerve = prim(&Primitive::Tube {
            points: vec![
                mm([30.0 * sx, 45.0, -44.0]),
                mm([16.0 * sx, 22.0, -32.0]),
                mm([5.0 * sx, 8.0, -18.0]),
            ],
            radii: vec![2.0 * MM; 3],
        });
        ops::paint(&mut labels, &nerve, id::OPTIC, |c| {
            matches!(
                c,
                id::SOFT | id::TABLE | id::DIPLOE | id::CSF | id::CEREBRUM_GM
            )
        })
        .map_err(img("optic nerves"))?;
        let maxillary = prim(&Primitive::Ellipsoid {
            c: mm([24.0 * sx, 52.0, -70.0]),
            r: [11.0 * MM, 16.0 * MM, 14.0 * MM],
        });
        ops::paint(&mut labels, &maxillary, id::MAXILLARY_SINUS, |c| {
            c == id::SOFT
        })
        .map_err(img("sinuses"))?;
    }
    let frontal = prim(&Primitive::Ellipsoid {
        c: mm([0.0, 74.0, -22.0]),
        r: [14.0 * MM, 5.0 * MM, 9.0 * MM],
    });
    ops::paint(&mut labels, &frontal, id::FRONTAL_SINUS, |c| {
        matches!(c, id::SOFT | id::TABLE | id::DIPLOE)
    })
    .map_err(img("sinuses"))?;
    let mandible = prim(&Primitive::Tube {
        points: vec![
            mm([-62.0, -15.0, -55.0]),
            mm([-50.0, -2.0, -100.0]),
            mm([-36.0, 42.0, -114.0]),
            mm([0.0, 70.0, -118.0]),
            mm([36.0, 42.0, -114.0]),
            mm([50.0, -2.0, -100.0]),
            mm([62.0, -15.0, -55.0]),
        ],
        radii: vec![6.0 * MM; 7],
    });
    ops::paint(&mut labels, &mandible, id::MANDIBLE, |c| c == id::SOFT).map_err(img("mandible"))?;
    st.lap("face");

    // --- Muscles: temporalis (soft tissue within 8 mm outside the skull over the temporal
    // fossa), masseter (lateral to the mandibular ramus) and the posterior neck muscles
    // (soft tissue behind the spine below the skull base, deeper than 4 mm).
    let mut muscle = grid.like(false);
    for n in 0..labels.len() {
        if labels.data()[n] != id::SOFT {
            continue;
        }
        let [x, y, z] = template_mm(n);
        let near_skull = from_icv.data()[n] <= (opts.skull_thickness + 8.0 * MM) as f32;
        let deep = depth.data()[n] >= (opts.skin_thickness + 2.0 * MM) as f32;
        let temporalis = near_skull
            && deep
            && x.abs() > 45.0
            && (-40.0..=25.0).contains(&y)
            && (-40.0..=25.0).contains(&z);
        let masseter =
            deep && x.abs() > 42.0 && (-20.0..=25.0).contains(&y) && (-105.0..=-60.0).contains(&z);
        let neck = depth.data()[n] >= 4.0 * MM as f32 && z < -80.0 && y < axis_y(z) - 14.0;
        muscle.data_mut()[n] = temporalis || masseter || neck;
    }
    ops::paint(&mut labels, &muscle, id::MUSCLE, |c| c == id::SOFT).map_err(img("muscles"))?;
    st.lap("muscles");

    // --- Skin: the outer layer of the head, over everything but the eyes.
    for n in 0..labels.len() {
        if head.data()[n]
            && depth.data()[n] <= opts.skin_thickness as f32
            && labels.data()[n] != id::EYE
        {
            labels.data_mut()[n] = id::SKIN;
        }
    }
    // Nothing outside the head.
    for n in 0..labels.len() {
        if !head.data()[n] {
            labels.data_mut()[n] = 0;
        }
    }
    st.lap("skin");

    Ok(BuiltHead {
        labels,
        compartments: comp,
        timings: st.timings,
    })
}

/// Whether label `c` is intracranial (may be overwritten by a ventricle channel).
fn icv_label(c: u8) -> bool {
    matches!(
        c,
        id::CSF
            | id::CEREBRUM_GM
            | id::CEREBRUM_WM
            | id::MIDBRAIN
            | id::PONS
            | id::LAT_VENT_L
            | id::LAT_VENT_R
            | id::THIRD_VENT
            | id::FOURTH_VENT
    )
}

/// Trilinear interpolation of `v` at fractional voxel coordinate `c`; 0 outside the grid.
pub fn trilinear(v: &GreyVolume, c: [f64; 3]) -> f32 {
    let d = v.dims();
    let mut base = [0usize; 3];
    let mut frac = [0.0f64; 3];
    for a in 0..3 {
        if !(c[a] > -1.0 && c[a] < d[a] as f64) {
            return 0.0;
        }
        let f = c[a].floor();
        base[a] = f.max(0.0) as usize;
        frac[a] = c[a] - f;
        if f < 0.0 {
            // Between the virtual voxel −1 (0) and voxel 0.
            base[a] = usize::MAX;
        }
    }
    let mut acc = 0.0f64;
    for corner in 0..8 {
        let mut w = 1.0;
        let mut idx = [0usize; 3];
        let mut inside = true;
        for a in 0..3 {
            let up = (corner >> a) & 1 == 1;
            w *= if up { frac[a] } else { 1.0 - frac[a] };
            let ia = if base[a] == usize::MAX {
                if up {
                    0
                } else {
                    inside = false;
                    0
                }
            } else {
                base[a] + up as usize
            };
            if ia >= d[a] {
                inside = false;
            }
            idx[a] = ia;
        }
        if inside && w > 0.0 {
            acc += w * v.at(idx[0], idx[1], idx[2]) as f64;
        }
    }
    acc as f32
}

/// Mean over a (2r+1)² window of a row-major `nx × ny` field, shrinking at the borders.
fn box_mean_2d(f: &[f64], nx: usize, ny: usize, r: usize) -> Vec<f64> {
    let mut out = vec![0.0; f.len()];
    for j in 0..ny {
        for i in 0..nx {
            let (mut s, mut c) = (0.0, 0.0);
            for jj in j.saturating_sub(r)..=(j + r).min(ny - 1) {
                for ii in i.saturating_sub(r)..=(i + r).min(nx - 1) {
                    s += f[ii + nx * jj];
                    c += 1.0;
                }
            }
            out[i + nx * j] = s / c;
        }
    }
    out
}

/// Check the ids used by the recipe against a structure table (the shipped one in tests).
pub fn check_ids(table: &StructureTable) -> Result<(), String> {
    let pairs = [
        ("skin", id::SKIN),
        ("muscle", id::MUSCLE),
        ("soft_tissue", id::SOFT),
        ("skull_table", id::TABLE),
        ("skull_diploe", id::DIPLOE),
        ("mandible", id::MANDIBLE),
        ("cervical_vertebrae", id::VERTEBRA),
        ("intervertebral_discs", id::DISC),
        ("csf", id::CSF),
        ("frontal_sinus", id::FRONTAL_SINUS),
        ("maxillary_sinus", id::MAXILLARY_SINUS),
        ("cerebrum_grey_matter", id::CEREBRUM_GM),
        ("cerebellum_grey_matter", id::CEREBELLUM_GM),
        ("cerebrum_white_matter", id::CEREBRUM_WM),
        ("cerebellum_white_matter", id::CEREBELLUM_WM),
        ("eyes", id::EYE),
        ("optic_nerves", id::OPTIC),
        ("medulla", id::MEDULLA),
        ("midbrain", id::MIDBRAIN),
        ("pons", id::PONS),
        ("spinal_cord", id::CORD),
        ("lateral_ventricle_right", id::LAT_VENT_R),
        ("lateral_ventricle_left", id::LAT_VENT_L),
        ("third_ventricle", id::THIRD_VENT),
        ("fourth_ventricle", id::FOURTH_VENT),
        ("cerebral_aqueduct", id::AQUEDUCT),
        ("foramen_of_monro", id::MONRO),
        ("venous_sinuses", id::VENOUS),
    ];
    for (key, want) in pairs {
        match table.by_key(key) {
            Some(s) if s.id == want && !s.is_membrane() => {}
            Some(s) => return Err(format!("{key}: table id {} but recipe uses {want}", s.id)),
            None => return Err(format!("{key}: not in the table")),
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn recipe_ids_match_the_structure_table() {
        check_ids(&StructureTable::default_table()).unwrap();
    }

    #[test]
    fn trilinear_interpolates_and_is_zero_outside() {
        let mut v =
            Volume::new([2, 2, 2], axis_aligned_affine([1.0; 3], [0.0; 3]), 0.0f32).unwrap();
        v.set(1, 0, 0, 8.0);
        assert_eq!(trilinear(&v, [0.5, 0.0, 0.0]), 4.0);
        assert_eq!(trilinear(&v, [1.0, 0.0, 0.0]), 8.0);
        assert_eq!(trilinear(&v, [0.5, 0.5, 0.5]), 1.0);
        assert_eq!(trilinear(&v, [1.5, 0.0, 0.0]), 4.0);
        assert_eq!(trilinear(&v, [2.5, 0.0, 0.0]), 0.0);
        assert_eq!(trilinear(&v, [-0.5, 0.0, 0.0]), 0.0);
    }

    #[test]
    fn box_mean_averages_the_window() {
        let f = vec![0.0, 0.0, 9.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0];
        let m = box_mean_2d(&f, 3, 3, 1);
        assert!((m[4] - 1.0).abs() < 1e-12);
        assert!((m[2] - 9.0 / 4.0).abs() < 1e-12);
    }

    #[test]
    fn options_are_validated() {
        let ok = HeadOptions::default();
        assert!(ok.validate().is_ok());
        let bad = HeadOptions {
            scale: [1.0, 0.1, 1.0],
            ..ok.clone()
        };
        assert!(bad.validate().unwrap_err().to_string().contains("scale"));
        let thin = HeadOptions {
            skull_thickness: 3.0 * MM,
            ..ok
        };
        assert!(thin
            .validate()
            .unwrap_err()
            .to_string()
            .contains("table_thickness"));
        let s = HeadOptions::scale_to(0.2, 0.16, 0.19, 0.152);
        assert!((s[1] - 0.95).abs() < 1e-12 && (s[0] - 0.95).abs() < 1e-12);
    }
}
