//! Every image operation rejects bad input with an error that names what is wrong.

use headmodel::image::ops::{self, Connectivity, ResampleOptions};
use headmodel::image::{axis_aligned_affine, ImageError, Mask, Volume};

fn mask(dims: [usize; 3]) -> Mask {
    Volume::new(dims, axis_aligned_affine([1e-3; 3], [0.0; 3]), false).unwrap()
}

fn msg(e: ImageError) -> String {
    e.to_string()
}

#[test]
fn booleans_and_paint_refuse_different_grids() {
    let a = mask([4, 4, 4]);
    let b = mask([4, 4, 5]);
    for (name, r) in [
        ("union", ops::union(&a, &b)),
        ("intersection", ops::intersection(&a, &b)),
        ("difference", ops::difference(&a, &b)),
    ] {
        let e = msg(r.unwrap_err());
        assert!(
            e.contains("different grids") && e.contains("[4, 4, 5]"),
            "{name}: {e}"
        );
    }
    let mut labels = a.like(0u8);
    let e = msg(ops::paint(&mut labels, &b, 3, |_| true).unwrap_err());
    assert!(e.contains("paint"), "{e}");
}

#[test]
fn parameters_out_of_range_are_named() {
    let m = mask([6, 6, 6]);
    let g = m.like(1.0f32);
    let cases: Vec<(&str, Result<(), ImageError>)> = vec![
        ("radius", ops::dilate(&m, -1e-3).map(|_| ())),
        ("radius", ops::erode(&m, f64::NAN).map(|_| ())),
        ("radius", ops::open(&m, f64::INFINITY).map(|_| ())),
        ("radius", ops::close(&m, -1.0).map(|_| ())),
        ("sigma", ops::gaussian(&g, f64::NAN).map(|_| ())),
        ("sigma", ops::gaussian_mask(&m, -1.0).map(|_| ())),
        ("radius", ops::median_filter(&g, 99).map(|_| ())),
        (
            "seed",
            ops::flood_fill(&m, [9, 0, 0], Connectivity::Six).map(|_| ()),
        ),
        ("threshold", ops::threshold(&g, 2.0, 1.0).map(|_| ())),
        ("axis", ops::fill_holes_slices(&m, 3).map(|_| ())),
        (
            "spacing",
            ops::resample_labels(&m.like(1u8), [0.0, 1e-3, 1e-3], &ResampleOptions::default())
                .map(|_| ()),
        ),
    ];
    for (what, r) in cases {
        let e = msg(r.expect_err(what)).to_lowercase();
        assert!(e.contains(what), "error should name the {what}: {e}");
    }
}
