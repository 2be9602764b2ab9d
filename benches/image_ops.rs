//! Timings of the image operations on a default-head-sized synthetic volume.
//!
//! Run: `cargo bench --bench image_ops`. Builds a 200×230×200 grid of 1 mm voxels holding an
//! ellipsoidal "head" of nested shells (scalp, skull, CSF, grey and white matter, a thin
//! 1 mm membrane) and prints the median of three timings of each operation.

use std::time::Instant;

use headmodel::image::ops::{self, Connectivity, ResampleOptions};
use headmodel::image::{axis_aligned_affine, LabelVolume, Volume};

fn head() -> LabelVolume {
    let dims = [200, 230, 200];
    let mut v = Volume::new(
        dims,
        axis_aligned_affine([1e-3; 3], [-0.1, -0.115, -0.1]),
        0u8,
    )
    .expect("valid grid");
    let c = [99.5, 114.5, 99.5];
    let semi = [80.0, 100.0, 85.0];
    for k in 0..dims[2] {
        for j in 0..dims[1] {
            for i in 0..dims[0] {
                let p = [i as f64, j as f64, k as f64];
                // Normalised ellipsoidal radius and an approximate depth below the surface (mm).
                let rho = (0..3)
                    .map(|a| ((p[a] - c[a]) / semi[a]).powi(2))
                    .sum::<f64>()
                    .sqrt();
                let depth = (1.0 - rho) * 85.0;
                let l = if depth < 0.0 {
                    0
                } else if depth < 5.0 {
                    1 // scalp
                } else if depth < 11.0 {
                    2 // skull
                } else if depth < 13.0 {
                    3 // CSF
                } else if depth < 14.0 {
                    6 // a 1 mm membrane
                } else if depth < 18.0 {
                    3
                } else if depth < 22.0 {
                    4 // grey matter
                } else {
                    5 // white matter
                };
                v.set(i, j, k, l);
            }
        }
    }
    v
}

fn median_of_3(mut f: impl FnMut()) -> f64 {
    let mut t: Vec<f64> = (0..3)
        .map(|_| {
            let s = Instant::now();
            f();
            s.elapsed().as_secs_f64()
        })
        .collect();
    t.sort_by(f64::total_cmp);
    t[1]
}

fn main() {
    let t0 = Instant::now();
    let labels = head();
    println!(
        "synthetic head {:?} voxels of 1 mm ({} voxels) built in {:.2} s; rayon threads: {}",
        labels.dims(),
        labels.len(),
        t0.elapsed().as_secs_f64(),
        rayon::current_num_threads()
    );
    let head_mask = labels.map(|&l| l != 0);
    let skull = ops::label_mask(&labels, 2);
    let brain = ops::merge_labels(&labels, &[4, 5], 4).map(|&l| l == 4);
    let grey = labels.map(|&l| l as f32);

    let mut rows: Vec<(&str, f64)> = Vec::new();
    rows.push((
        "edt_squared (head mask)",
        median_of_3(|| {
            std::hint::black_box(ops::edt_squared(&head_mask));
        }),
    ));
    rows.push((
        "dilate 3 mm (head mask)",
        median_of_3(|| {
            std::hint::black_box(ops::dilate(&head_mask, 3e-3).unwrap());
        }),
    ));
    rows.push((
        "erode 3 mm (head mask)",
        median_of_3(|| {
            std::hint::black_box(ops::erode(&head_mask, 3e-3).unwrap());
        }),
    ));
    rows.push((
        "signed_distance (brain)",
        median_of_3(|| {
            std::hint::black_box(ops::signed_distance(&brain));
        }),
    ));
    rows.push((
        "gaussian 2 mm (f32)",
        median_of_3(|| {
            std::hint::black_box(ops::gaussian(&grey, 2e-3).unwrap());
        }),
    ));
    rows.push((
        "gaussian 1 mm (f32, FIR)",
        median_of_3(|| {
            std::hint::black_box(ops::gaussian(&grey, 1e-3).unwrap());
        }),
    ));
    rows.push((
        "mean_filter r = 2",
        median_of_3(|| {
            std::hint::black_box(ops::mean_filter(&grey, 2));
        }),
    ));
    rows.push((
        "median_filter r = 1",
        median_of_3(|| {
            std::hint::black_box(ops::median_filter(&grey, 1).unwrap());
        }),
    ));
    rows.push((
        "majority_filter r = 1",
        median_of_3(|| {
            std::hint::black_box(ops::majority_filter(&brain, 1));
        }),
    ));
    rows.push((
        "label_components 26 (skull)",
        median_of_3(|| {
            std::hint::black_box(ops::label_components(&skull, Connectivity::TwentySix));
        }),
    ));
    rows.push((
        "label_components 6 (head)",
        median_of_3(|| {
            std::hint::black_box(ops::label_components(&head_mask, Connectivity::Six));
        }),
    ));
    rows.push((
        "fill_cavities (skull)",
        median_of_3(|| {
            std::hint::black_box(ops::fill_cavities(&skull));
        }),
    ));
    rows.push((
        "smooth_labels 1 mm (7 labels)",
        median_of_3(|| {
            std::hint::black_box(ops::smooth_labels(&labels, 1e-3).unwrap());
        }),
    ));
    let mut report = None;
    rows.push((
        "resample_labels to 2 mm",
        median_of_3(|| {
            report = Some(
                ops::resample_labels(&labels, [2e-3; 3], &ResampleOptions::default())
                    .unwrap()
                    .1,
            );
        }),
    ));
    let thin = ResampleOptions {
        preserve_thin: true,
        ..Default::default()
    };
    let mut report_thin = None;
    rows.push((
        "resample_labels 2 mm, preserve_thin",
        median_of_3(|| {
            report_thin = Some(ops::resample_labels(&labels, [2e-3; 3], &thin).unwrap().1);
        }),
    ));
    println!("\n{:<36} {:>10}", "operation", "median s");
    for (name, t) in &rows {
        println!("{name:<36} {t:>10.3}");
    }
    if let Some(r) = report {
        println!("\nresample report:\n{r}");
    }
    if let Some(r) = report_thin {
        println!("resample report with preserve_thin:\n{r}");
    }
}
