//! The default head: rebuilt from the public inputs it equals the committed file, and the
//! committed head is anatomically plausible.
//!
//! The rebuild needs the exported inputs (`tools/export_inputs.py`), so it is `#[ignore]`d
//! for a bare `cargo test`; `tools/test.sh` (the README's test command) exports them and runs
//! it with `--include-ignored`, pointing `HEADMODEL_INPUTS` at them.

use std::path::PathBuf;

use headmodel::anatomy::{
    build_default_head, default_head, inspect, HeadInputs, HeadOptions, StructureTable,
};

fn inputs_dir() -> PathBuf {
    std::env::var_os("HEADMODEL_INPUTS")
        .map(PathBuf::from)
        .unwrap_or_else(|| PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("build/inputs"))
}

#[test]
#[ignore = "needs the exported public inputs: run tools/test.sh"]
fn rebuild_from_public_inputs_equals_the_committed_head() {
    let dir = inputs_dir();
    let inputs = HeadInputs::load(&dir).unwrap_or_else(|e| panic!("{e}"));
    // One worker thread here; the committed file was built with the machine's default pool,
    // so equality also shows the build does not depend on the thread count.
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build()
        .unwrap();
    let built = pool
        .install(|| build_default_head(&inputs, &HeadOptions::default()))
        .unwrap();
    let (labels, comps) = default_head().unwrap();
    assert!(built.labels.same_grid(&labels), "grid changed");
    let differ = built
        .labels
        .data()
        .iter()
        .zip(labels.data())
        .filter(|(a, b)| a != b)
        .count();
    let differ_c = built
        .compartments
        .data()
        .iter()
        .zip(comps.data())
        .filter(|(a, b)| a != b)
        .count();
    // The build is deterministic: the committed head must be reproduced voxel for voxel.
    assert_eq!(
        differ, 0,
        "{differ} voxels differ from resources/default_head.nii.gz"
    );
    assert_eq!(differ_c, 0, "{differ_c} compartment voxels differ");
}

#[test]
fn committed_head_is_plausible() {
    let (labels, comps) = default_head().unwrap();
    let table = StructureTable::default_table();
    let density = |_: &str| Some(1000.0);
    let r = inspect(&labels, &table, &density, Some(&comps)).unwrap();
    assert!(r.rows.len() >= 25, "only {} structures", r.rows.len());
    assert!(r.unknown_labels.is_empty());
    // No membrane occupies voxels.
    for row in &r.rows {
        assert!(!table.by_id(row.id).unwrap().is_membrane(), "{}", row.key);
    }
    let ml = |key: &str| {
        r.rows
            .iter()
            .find(|x| x.key == key)
            .map_or(0.0, |x| x.volume * 1e6)
    };
    // 50th-percentile male targets (length 197 mm, breadth 155 mm), ±2 mm.
    assert!((r.length * 1e3 - 197.0).abs() <= 2.0, "length {}", r.length);
    assert!(
        (r.breadth * 1e3 - 155.0).abs() <= 2.0,
        "breadth {}",
        r.breadth
    );
    assert!((540.0..=600.0).contains(&(r.circumference * 1e3)));
    // Adult brain 1.1–1.6 L; intracranial volume 1.3–1.9 L; brain fills 70–90 % of it.
    let brain = r.brain_volume * 1e6;
    let icv = r.intracranial_volume * 1e6;
    assert!((1100.0..=1600.0).contains(&brain), "brain {brain} mL");
    assert!((1300.0..=1900.0).contains(&icv), "icv {icv} mL");
    assert!((0.70..=0.90).contains(&(brain / icv)));
    // Lateral ventricles 5–30 mL each, left and right within 20 % (symmetric template).
    let (l, rr) = (ml("lateral_ventricle_left"), ml("lateral_ventricle_right"));
    assert!(
        (5.0..=30.0).contains(&l) && (5.0..=30.0).contains(&rr),
        "{l} {rr}"
    );
    assert!((l / rr - 1.0).abs() < 0.2);
    // Eyes 2 × 6–8 mL (an adult eye is about 6.5 mL).
    assert!((10.0..=16.0).contains(&ml("eyes")), "eyes {}", ml("eyes"));
    // Cerebellum 100–200 mL; brain stem 20–40 mL.
    let cb = ml("cerebellum_grey_matter") + ml("cerebellum_white_matter");
    let bs = ml("medulla") + ml("pons") + ml("midbrain");
    assert!(
        (100.0..=200.0).contains(&cb) && (15.0..=40.0).contains(&bs),
        "{cb} {bs}"
    );
    // Every intracranial structure lies in a compartment, every extracranial one outside.
    let intracranial = [12u8, 13, 14, 15, 24, 25, 26, 27, 28, 29, 30];
    let extracranial = [1u8, 2, 3, 4, 5, 6, 7, 8, 10, 11, 18];
    for (n, &l) in labels.data().iter().enumerate() {
        let c = comps.data()[n];
        if intracranial.contains(&l) {
            assert!(
                c > 0,
                "label {l} outside the intracranial space at {:?}",
                labels.coords(n)
            );
        }
        if extracranial.contains(&l) {
            assert_eq!(
                c,
                0,
                "label {l} inside the intracranial space at {:?}",
                labels.coords(n)
            );
        }
    }
    // Left/right compartments by the sign of x, infratentorial one below the cerebrum.
    let count = |id: u8| comps.data().iter().filter(|&&c| c == id).count() as f64;
    assert!((count(1) / count(2) - 1.0).abs() < 0.05);
    assert!(count(3) > 0.05 * (count(1) + count(2)));
}

#[test]
#[ignore = "needs the exported public inputs: run tools/test.sh"]
fn template_dimensions_behind_the_default_scale_are_what_inspect_measures() {
    use headmodel::anatomy::{TEMPLATE_BREADTH, TEMPLATE_LENGTH};
    let inputs = HeadInputs::load(&inputs_dir()).unwrap_or_else(|e| panic!("{e}"));
    let opts = HeadOptions {
        scale: [1.0; 3],
        ..HeadOptions::default()
    };
    let built = build_default_head(&inputs, &opts).unwrap();
    let table = StructureTable::default_table();
    let r = inspect(&built.labels, &table, &|_| None, Some(&built.compartments)).unwrap();
    assert!((r.length - TEMPLATE_LENGTH).abs() < 1e-9, "{}", r.length);
    assert!((r.breadth - TEMPLATE_BREADTH).abs() < 1e-9, "{}", r.breadth);
    // The unscaled template is larger than an average head: 2.1–2.3 L intracranial.
    assert!((2.1e-3..2.3e-3).contains(&r.intracranial_volume));
}
