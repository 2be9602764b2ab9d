//! `headmodel inspect`: per-structure volumes and masses, head dimensions, a slice montage.
//!
//! Definitions (all on the label volume; any non-zero label is head):
//! * **volume** of a structure: voxel count × voxel volume; **mass**: volume × the density
//!   of the structure's material.
//! * **reference level** z_ref: the top of the eyes if the volume has eyes, else the lowest
//!   brain voxel. Measurements "above the brow" use the axial slices with z ≥ z_ref.
//! * **length**: the largest anterior–posterior (y) extent of the head in the mid-sagittal
//!   voxel plane (x nearest 0) over the slices above z_ref (glabella–opisthocranion).
//! * **breadth**: the largest left–right (x) extent of the head over the slices above z_ref.
//! * **height**: vertex (highest head voxel) to menton (lowest mandible voxel), or to the
//!   lowest head voxel if there is no mandible.
//! * **circumference**: the perimeter of the convex hull of the head's voxel centres in the
//!   axial slice where the length is measured (a tape measure spans concavities).
//! * **brain volume**: cerebrum, cerebellum and brain stem (the paper's injured-volume
//!   reference); **intracranial volume**: the voxels of the compartment volume > 0 when
//!   given, else brain + CSF + ventricles + venous sinuses (which then includes the CSF of
//!   the spinal canal).

use std::path::Path;

use super::structures::StructureTable;
use crate::image::{ImageError, LabelVolume};

/// Keys of the brain structures (cerebrum, cerebellum, brain stem).
pub const BRAIN_KEYS: [&str; 7] = [
    "cerebrum_grey_matter",
    "cerebellum_grey_matter",
    "cerebrum_white_matter",
    "cerebellum_white_matter",
    "medulla",
    "midbrain",
    "pons",
];

/// Keys counted as intracranial when no compartment volume is given.
const INTRACRANIAL_EXTRA: [&str; 8] = [
    "csf",
    "lateral_ventricle_right",
    "lateral_ventricle_left",
    "third_ventricle",
    "fourth_ventricle",
    "cerebral_aqueduct",
    "foramen_of_monro",
    "venous_sinuses",
];

/// One row of the report.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct StructureRow {
    /// Label id.
    pub id: u8,
    /// Structure key.
    pub key: String,
    /// Voxel count.
    pub voxels: usize,
    /// Volume, m³.
    pub volume: f64,
    /// Mass, kg (`None` if the material has no known density).
    pub mass: Option<f64>,
}

/// The inspection report of a label volume.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct HeadReport {
    /// Grid dimensions.
    pub dims: [usize; 3],
    /// Voxel spacing, m.
    pub spacing: [f64; 3],
    /// Per-structure rows, in table order, for labels present (and unknown labels last).
    pub rows: Vec<StructureRow>,
    /// Labels in the volume that the table does not know.
    pub unknown_labels: Vec<u8>,
    /// Head length, m.
    pub length: f64,
    /// Head breadth, m.
    pub breadth: f64,
    /// Head height (vertex–menton), m.
    pub height: f64,
    /// Head circumference, m.
    pub circumference: f64,
    /// Brain volume, m³.
    pub brain_volume: f64,
    /// Intracranial volume, m³.
    pub intracranial_volume: f64,
    /// Head mass, kg (structures without a density are left out and listed).
    pub mass: f64,
    /// Keys of the structures whose material has no density.
    pub without_density: Vec<String>,
}

/// Inspect `labels` with `table`; `density(material_key)` gives kg/m³; `compartments`, if
/// given, must share the grid.
pub fn inspect(
    labels: &LabelVolume,
    table: &StructureTable,
    density: &dyn Fn(&str) -> Option<f64>,
    compartments: Option<&LabelVolume>,
) -> Result<HeadReport, ImageError> {
    if let Some(c) = compartments {
        labels.require_same_grid(c, "inspect (compartments)")?;
    }
    let mut counts = [0usize; 256];
    for &l in labels.data() {
        counts[l as usize] += 1;
    }
    let vv = labels.voxel_volume();
    let mut rows = Vec::new();
    let mut mass = 0.0;
    let mut without_density = Vec::new();
    for s in table.structures() {
        let n = counts[s.id as usize];
        if n == 0 {
            continue;
        }
        let m = density(&s.material).map(|rho| rho * n as f64 * vv);
        match m {
            Some(m) => mass += m,
            None => without_density.push(s.key.clone()),
        }
        rows.push(StructureRow {
            id: s.id,
            key: s.key.clone(),
            voxels: n,
            volume: n as f64 * vv,
            mass: m,
        });
    }
    let unknown_labels: Vec<u8> = (1..=255u8)
        .filter(|&l| counts[l as usize] > 0 && table.by_id(l).is_none())
        .collect();
    let vol_of = |keys: &[&str]| -> f64 {
        keys.iter()
            .filter_map(|k| table.by_key(k))
            .map(|s| counts[s.id as usize] as f64 * vv)
            .sum()
    };
    let brain_volume = vol_of(&BRAIN_KEYS);
    let intracranial_volume = match compartments {
        Some(c) => c.data().iter().filter(|&&x| x > 0).count() as f64 * vv,
        None => brain_volume + vol_of(&INTRACRANIAL_EXTRA),
    };
    let dims_m = measure(labels, table);
    Ok(HeadReport {
        dims: labels.dims(),
        spacing: labels.spacing(),
        rows,
        unknown_labels,
        length: dims_m.0,
        breadth: dims_m.1,
        height: dims_m.2,
        circumference: dims_m.3,
        brain_volume,
        intracranial_volume,
        mass,
        without_density,
    })
}

/// (length, breadth, height, circumference), m. Assumes an axis-aligned RAS grid (the
/// default head's); on other grids the extents are along the voxel axes.
fn measure(labels: &LabelVolume, table: &StructureTable) -> (f64, f64, f64, f64) {
    let [nx, ny, nz] = labels.dims();
    let sp = labels.spacing();
    let z_of = |k: usize| labels.voxel_to_world([0.0, 0.0, k as f64])[2];
    let ids = |keys: &[&str]| -> Vec<u8> {
        keys.iter()
            .filter_map(|k| table.by_key(k))
            .map(|s| s.id)
            .collect()
    };
    let eyes = ids(&["eyes"]);
    let brain = ids(&BRAIN_KEYS);
    let mandible = ids(&["mandible"]);
    // Per-slice extremes of a label set.
    let slice_has = |k: usize, set: &[u8]| -> bool {
        (0..ny).any(|j| (0..nx).any(|i| set.contains(&labels.at(i, j, k))))
    };
    let k_ref = (0..nz)
        .rev()
        .find(|&k| slice_has(k, &eyes))
        .or_else(|| (0..nz).find(|&k| slice_has(k, &brain)))
        .unwrap_or(0);
    let k_top = (0..nz).rev().find(|&k| {
        labels.data()[k * nx * ny..(k + 1) * nx * ny]
            .iter()
            .any(|&l| l > 0)
    });
    let Some(k_top) = k_top else {
        return (0.0, 0.0, 0.0, 0.0);
    };
    let k_bottom = (0..nz)
        .find(|&k| slice_has(k, &mandible))
        .or_else(|| {
            (0..nz).find(|&k| {
                labels.data()[k * nx * ny..(k + 1) * nx * ny]
                    .iter()
                    .any(|&l| l > 0)
            })
        })
        .unwrap_or(0);
    let i_mid = {
        let v = labels.world_to_voxel([0.0, 0.0, 0.0]);
        (v[0].round().max(0.0) as usize).min(nx - 1)
    };
    let mut length = (0.0, k_ref);
    let mut breadth: f64 = 0.0;
    for k in k_ref..=k_top {
        let js: Vec<usize> = (0..ny).filter(|&j| labels.at(i_mid, j, k) > 0).collect();
        if let (Some(a), Some(b)) = (js.first(), js.last()) {
            let l = (b - a + 1) as f64 * sp[1];
            if l > length.0 {
                length = (l, k);
            }
        }
        for j in 0..ny {
            let is: Vec<usize> = (0..nx).filter(|&i| labels.at(i, j, k) > 0).collect();
            if let (Some(a), Some(b)) = (is.first(), is.last()) {
                breadth = breadth.max((b - a + 1) as f64 * sp[0]);
            }
        }
    }
    let height = z_of(k_top) - z_of(k_bottom) + sp[2];
    // Convex hull (monotone chain) of the slice's voxel corners.
    let k = length.1;
    let mut pts = Vec::new();
    for j in 0..ny {
        let is: Vec<usize> = (0..nx).filter(|&i| labels.at(i, j, k) > 0).collect();
        if let (Some(&a), Some(&b)) = (is.first(), is.last()) {
            for (i, dx) in [(a, -0.5), (b, 0.5)] {
                for dy in [-0.5, 0.5] {
                    pts.push(((i as f64 + dx) * sp[0], (j as f64 + dy) * sp[1]));
                }
            }
        }
    }
    let circumference = hull_perimeter(pts);
    (length.0, breadth, height, circumference)
}

/// Perimeter of the convex hull of 2-D points (Andrew's monotone chain).
pub fn hull_perimeter(mut pts: Vec<(f64, f64)>) -> f64 {
    pts.sort_by(|a, b| a.partial_cmp(b).expect("finite points"));
    pts.dedup();
    if pts.len() < 2 {
        return 0.0;
    }
    let cross = |o: (f64, f64), a: (f64, f64), b: (f64, f64)| {
        (a.0 - o.0) * (b.1 - o.1) - (a.1 - o.1) * (b.0 - o.0)
    };
    let mut hull: Vec<(f64, f64)> = Vec::new();
    for pass in 0..2 {
        let start = hull.len();
        let iter: Box<dyn Iterator<Item = &(f64, f64)>> = if pass == 0 {
            Box::new(pts.iter())
        } else {
            Box::new(pts.iter().rev())
        };
        for &p in iter {
            while hull.len() >= start + 2
                && cross(hull[hull.len() - 2], hull[hull.len() - 1], p) <= 0.0
            {
                hull.pop();
            }
            hull.push(p);
        }
        hull.pop();
    }
    let n = hull.len();
    (0..n)
        .map(|i| {
            let (a, b) = (hull[i], hull[(i + 1) % n]);
            ((a.0 - b.0).powi(2) + (a.1 - b.1).powi(2)).sqrt()
        })
        .sum()
}

impl std::fmt::Display for HeadReport {
    /// The table `headmodel inspect` prints.
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        writeln!(
            f,
            "grid {}×{}×{} voxels, spacing {:.3}×{:.3}×{:.3} mm",
            self.dims[0],
            self.dims[1],
            self.dims[2],
            self.spacing[0] * 1e3,
            self.spacing[1] * 1e3,
            self.spacing[2] * 1e3
        )?;
        writeln!(
            f,
            "{:>3}  {:<26} {:>10} {:>11} {:>10}",
            "id", "structure", "voxels", "volume mL", "mass g"
        )?;
        for r in &self.rows {
            let m = r
                .mass
                .map_or("-".to_string(), |m| format!("{:.1}", m * 1e3));
            writeln!(
                f,
                "{:>3}  {:<26} {:>10} {:>11.2} {:>10}",
                r.id,
                r.key,
                r.voxels,
                r.volume * 1e6,
                m
            )?;
        }
        writeln!(f, "structures with non-zero volume: {}", self.rows.len())?;
        if !self.unknown_labels.is_empty() {
            writeln!(
                f,
                "labels not in the structure table: {:?}",
                self.unknown_labels
            )?;
        }
        writeln!(f, "head length        {:8.1} mm", self.length * 1e3)?;
        writeln!(f, "head breadth       {:8.1} mm", self.breadth * 1e3)?;
        writeln!(
            f,
            "head height        {:8.1} mm (vertex to menton)",
            self.height * 1e3
        )?;
        writeln!(f, "head circumference {:8.1} mm", self.circumference * 1e3)?;
        writeln!(f, "brain volume       {:8.1} mL", self.brain_volume * 1e6)?;
        writeln!(
            f,
            "intracranial volume{:8.1} mL",
            self.intracranial_volume * 1e6
        )?;
        write!(f, "head mass          {:8.3} kg", self.mass)?;
        if !self.without_density.is_empty() {
            write!(f, " (without {:?}: no density)", self.without_density)?;
        }
        writeln!(f)
    }
}

/// Write a PNG montage of the axial, coronal and mid-sagittal slices through the head's
/// bounding-box centre (sagittal at x nearest 0), coloured by structure, each voxel drawn
/// as `zoom`×`zoom` pixels, anterior up in the axial panel and superior up in the others.
pub fn write_montage(
    path: &Path,
    labels: &LabelVolume,
    table: &StructureTable,
    zoom: usize,
) -> Result<(), ImageError> {
    let [nx, ny, nz] = labels.dims();
    let (mut lo, mut hi) = ([usize::MAX; 3], [0usize; 3]);
    for (n, &l) in labels.data().iter().enumerate() {
        if l > 0 {
            let c = labels.coords(n);
            for a in 0..3 {
                lo[a] = lo[a].min(c[a]);
                hi[a] = hi[a].max(c[a]);
            }
        }
    }
    if lo[0] == usize::MAX {
        return Err(ImageError::InvalidArgument {
            name: "labels".into(),
            reason: "the volume is empty (all background): nothing to draw".into(),
        });
    }
    let centre = [
        (lo[0] + hi[0]) / 2,
        (lo[1] + hi[1]) / 2,
        (lo[2] + hi[2]) / 2,
    ];
    let i_mid = {
        let v = labels.world_to_voxel([0.0, 0.0, 0.0]);
        (v[0].round().max(0.0) as usize).min(nx - 1)
    };
    let colour = |l: u8| -> [u8; 3] {
        if l == 0 {
            [0, 0, 0]
        } else {
            table.by_id(l).map_or([255, 0, 255], |s| s.colour)
        }
    };
    // Panels: (width, height, sampler(col, row_from_top) -> label)
    let axial = (
        nx,
        ny,
        Box::new(move |c: usize, r: usize| labels.at(c, ny - 1 - r, centre[2]))
            as Box<dyn Fn(usize, usize) -> u8>,
    );
    let coronal = (
        nx,
        nz,
        Box::new(move |c: usize, r: usize| labels.at(c, centre[1], nz - 1 - r))
            as Box<dyn Fn(usize, usize) -> u8>,
    );
    let sagittal = (
        ny,
        nz,
        Box::new(move |c: usize, r: usize| labels.at(i_mid, c, nz - 1 - r))
            as Box<dyn Fn(usize, usize) -> u8>,
    );
    let panels = [axial, coronal, sagittal];
    let gap = 4;
    let width = panels.iter().map(|p| p.0 * zoom).sum::<usize>() + gap * (panels.len() + 1);
    let panels_h = panels.iter().map(|p| p.1 * zoom).max().unwrap_or(0) + 2 * gap;
    // Legend: one swatch and "id key" per structure present, in table order.
    let mut present = [false; 256];
    for &l in labels.data() {
        present[l as usize] = true;
    }
    let entries: Vec<(u8, String, [u8; 3])> = (1..=255u8)
        .filter(|&l| present[l as usize])
        .map(|l| match table.by_id(l) {
            Some(s) => (l, s.key.clone(), s.colour),
            None => (l, "(not in the table)".to_string(), [255, 0, 255]),
        })
        .collect();
    let (col_w, row_h) = (230usize, 18usize);
    let cols = (width / col_w).max(1);
    let rows = entries.len().div_ceil(cols);
    let height = panels_h + rows * row_h + gap;
    let mut rgb = vec![32u8; width * height * 3];
    let mut x0 = gap;
    for (w, h, f) in &panels {
        for r in 0..*h {
            for c in 0..*w {
                let col = colour(f(c, r));
                for dy in 0..zoom {
                    for dx in 0..zoom {
                        let (x, y) = (x0 + c * zoom + dx, gap + r * zoom + dy);
                        let o = (y * width + x) * 3;
                        rgb[o..o + 3].copy_from_slice(&col);
                    }
                }
            }
        }
        x0 += w * zoom + gap;
    }
    draw_legend(
        path,
        &mut rgb,
        (width, height),
        panels_h,
        &entries,
        (col_w, row_h),
    )?;
    crate::plot::write_png_rgb(path, &rgb, width, height).map_err(|source| ImageError::Io {
        path: path.to_path_buf(),
        source,
    })
}

/// Draw the legend rows below the panels (swatch + text, embedded font).
fn draw_legend(
    path: &Path,
    rgb: &mut [u8],
    size: (usize, usize),
    top: usize,
    entries: &[(u8, String, [u8; 3])],
    (col_w, row_h): (usize, usize),
) -> Result<(), ImageError> {
    use plotters::prelude::*;
    let err = |e: &dyn std::fmt::Display| ImageError::Io {
        path: path.to_path_buf(),
        source: std::io::Error::other(format!("drawing the legend: {e}")),
    };
    if !crate::plot::ensure_font() {
        return Err(err(&"the embedded font could not be registered"));
    }
    let cols = (size.0 / col_w).max(1);
    let root = BitMapBackend::with_buffer(rgb, (size.0 as u32, size.1 as u32)).into_drawing_area();
    let font = ("sans-serif", 13)
        .into_font()
        .color(&RGBColor(230, 230, 230));
    for (n, (id, key, c)) in entries.iter().enumerate() {
        let x = (4 + (n % cols) * col_w) as i32;
        let y = (top + (n / cols) * row_h) as i32;
        root.draw(&Rectangle::new(
            [(x, y + 2), (x + 12, y + 14)],
            RGBColor(c[0], c[1], c[2]).filled(),
        ))
        .map_err(|e| err(&e))?;
        root.draw(&Text::new(
            format!("{id:>2} {key}"),
            (x + 18, y + 1),
            font.clone(),
        ))
        .map_err(|e| err(&e))?;
    }
    root.present().map_err(|e| err(&e))?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::image::{axis_aligned_affine, Volume};

    #[test]
    fn hull_perimeter_of_a_square_and_a_circle() {
        let sq = vec![(0.0, 0.0), (1.0, 0.0), (1.0, 1.0), (0.0, 1.0), (0.5, 0.5)];
        assert!((hull_perimeter(sq) - 4.0).abs() < 1e-12);
        let circle: Vec<(f64, f64)> = (0..360)
            .map(|d| {
                let t = (d as f64).to_radians();
                (t.cos(), t.sin())
            })
            .collect();
        assert!((hull_perimeter(circle) - 2.0 * std::f64::consts::PI).abs() < 1e-3);
    }

    /// A box "head" of known size: skin 20×30×10 voxels (2 mm), brain inside.
    #[test]
    fn report_on_a_box_head_matches_hand_counts() {
        let t = StructureTable::default_table();
        let a = axis_aligned_affine([2e-3; 3], [-0.02, -0.03, -0.01]);
        let mut v = Volume::new([22, 32, 12], a, 0u8).unwrap();
        for k in 1..11 {
            for j in 1..31 {
                for i in 1..21 {
                    v.set(i, j, k, 1);
                }
            }
        }
        for k in 3..9 {
            for j in 5..25 {
                for i in 5..15 {
                    v.set(i, j, k, 14);
                }
            }
        }
        let density = |m: &str| match m {
            "skin_soft_tissue" => Some(1200.0),
            "brain_white" => Some(1040.0),
            _ => None,
        };
        let r = inspect(&v, &t, &density, None).unwrap();
        let vv = 8e-9;
        assert_eq!(r.rows.len(), 2);
        assert_eq!(r.rows[1].voxels, 10 * 20 * 6);
        assert!((r.brain_volume - 1200.0 * vv).abs() < 1e-15);
        let skin_vox = (20 * 30 * 10 - 1200) as f64;
        assert!((r.mass - (skin_vox * vv * 1200.0 + 1200.0 * vv * 1040.0)).abs() < 1e-12);
        // No eyes: reference is the lowest brain slice; length in the x = 0 plane.
        assert!((r.length - 0.060).abs() < 1e-9, "{}", r.length);
        assert!((r.breadth - 0.040).abs() < 1e-9, "{}", r.breadth);
        assert!((r.height - 0.020).abs() < 1e-9, "{}", r.height);
        assert!(
            (r.circumference - 0.200).abs() < 1e-9,
            "{}",
            r.circumference
        );
        let text = r.to_string();
        assert!(text.contains("cerebrum_white_matter") && text.contains("head length"));
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("m.png");
        write_montage(&p, &v, &t, 2).unwrap();
        let dec = png::Decoder::new(std::io::BufReader::new(std::fs::File::open(&p).unwrap()));
        let info = dec.read_info().unwrap().info().clone();
        assert_eq!(info.width as usize, 2 * (22 + 22 + 32) + 16);
        // Panels (tallest: axial, 2·32 px, + 8) plus a one-column legend of two 18 px rows
        // (skin, white matter) and a 4 px margin.
        assert_eq!(info.height as usize, 2 * 32 + 8 + 2 * 18 + 4);
        let empty = v.like(0u8);
        assert!(write_montage(&p, &empty, &t, 1).is_err());
    }
}
