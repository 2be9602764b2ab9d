//! Benchmark: Route 1 (voxel hexahedra) and Route 2 (BCC tetrahedra) on the embedded
//! default head at h = 2, 3, 4, 6, 8 mm (interface smoothing: 2, 3, 4, 6 mm).
//!
//! `cargo bench --bench mesh`. Prints, per element size: elements, nodes, shells, wall time
//! of `build_mesh` (median of 3; resampling, meshing, sets, axes and report included,
//! loading the head excluded; `resample_s` is the label resampling alone), peak resident memory of the run (Linux `VmHWM`, reset
//! before each size), the quality summary and the structures flagged by the report; then
//! the hex route with interface smoothing (time, minimum scaled Jacobian, summed volume
//! error before and after).

use std::time::Instant;

use headmodel::anatomy::{default_head, StructureTable};
use headmodel::image::ops::{resample_labels, ResampleOptions};
use headmodel::mesh::{build_mesh, MeshMethod, MeshOptions};

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(|a, b| a.partial_cmp(b).unwrap());
    v[v.len() / 2]
}

/// Peak resident set size in MiB since the last reset (Linux only; NaN elsewhere).
fn peak_mib() -> f64 {
    std::fs::read_to_string("/proc/self/status")
        .ok()
        .and_then(|s| {
            s.lines()
                .find(|l| l.starts_with("VmHWM:"))
                .and_then(|l| l.split_whitespace().nth(1)?.parse::<f64>().ok())
        })
        .map_or(f64::NAN, |kb| kb / 1024.0)
}

fn main() {
    let (labels, comp) = default_head().expect("embedded default head");
    let table = StructureTable::default_table();
    println!(
        "default head {:?} voxels; threads {}",
        labels.dims(),
        rayon::current_num_threads()
    );
    println!(
        "{:>5} {:>10} {:>10} {:>8} {:>9} {:>10} {:>9} {:>8} {:>8} {:>8} {:>8}  flagged",
        "h_mm",
        "elements",
        "nodes",
        "shells",
        "time_s",
        "resample_s",
        "peak_MiB",
        "minSJ",
        "avgSJ",
        "avgAR",
        "maxAR"
    );
    for h_mm in [2.0, 3.0, 4.0, 6.0, 8.0] {
        let opts = MeshOptions::with_element_size(h_mm * 1e-3);
        if std::env::var_os("HEADMODEL_BENCH_TET_ONLY").is_some() {
            continue;
        }
        let _ = std::fs::write("/proc/self/clear_refs", "5");
        let mut times = Vec::new();
        let mut last = None;
        for _ in 0..3 {
            let t = Instant::now();
            let r = build_mesh(&labels, Some(&comp), &table, &opts).expect("mesh");
            times.push(t.elapsed().as_secs_f64());
            last = Some(r);
        }
        let peak = peak_mib();
        // The resampling share of the time (labels only, as build_mesh does it).
        let ro = ResampleOptions {
            sigma_m: None,
            preserve_thin: true,
            tolerance: opts.volume_tolerance,
        };
        let mut rs = Vec::new();
        for _ in 0..3 {
            let t = Instant::now();
            let _ = resample_labels(&labels, [h_mm * 1e-3; 3], &ro).expect("resample");
            rs.push(t.elapsed().as_secs_f64());
        }
        let (_, rep) = last.expect("three runs");
        let q = &rep.quality;
        let flagged: Vec<String> = rep
            .flagged()
            .iter()
            .map(|s| format!("{} {:+.0}%", s.key, s.difference_percent))
            .collect();
        println!(
            "{:>5.1} {:>10} {:>10} {:>8} {:>9.3} {:>10.3} {:>9.0} {:>8.4} {:>8.4} {:>8.4} {:>8.4}  {}",
            h_mm,
            q.elements,
            q.nodes,
            q.shells,
            median(times),
            median(rs),
            peak,
            q.min_scaled_jacobian,
            q.avg_scaled_jacobian,
            q.avg_edge_aspect_ratio,
            q.max_edge_aspect_ratio,
            flagged.join(", ")
        );
    }
    tet_route(&labels, &comp, &table);
    if std::env::var_os("HEADMODEL_BENCH_TET_ONLY").is_none() {
        hex_smoothing(&labels, &comp, &table);
    }
}

/// Route 1 with interface smoothing: wall time (one run, against the plain route's),
/// minimum scaled Jacobian after, and the summed `|V_mesh − V_image|` over the structures
/// before and after smoothing.
fn hex_smoothing(
    labels: &headmodel::image::LabelVolume,
    comp: &headmodel::image::LabelVolume,
    table: &StructureTable,
) {
    println!(
        "\nhex route with interface smoothing\n{:>5} {:>10} {:>9} {:>9} {:>8} {:>12} {:>12}",
        "h_mm", "elements", "plain_s", "smooth_s", "minSJ", "dV_before", "dV_after"
    );
    for h_mm in [2.0, 3.0, 4.0, 6.0] {
        let mut opts = MeshOptions::with_element_size(h_mm * 1e-3);
        let t = Instant::now();
        let _ = build_mesh(labels, Some(comp), table, &opts).expect("mesh");
        let plain = t.elapsed().as_secs_f64();
        opts.hex_smoothing.enabled = true;
        let t = Instant::now();
        let (_, rep) = build_mesh(labels, Some(comp), table, &opts).expect("mesh");
        let smooth = t.elapsed().as_secs_f64();
        let sm = rep.hex_smoothing.as_ref().expect("smoothing report");
        let (mut e0, mut e1) = (0.0, 0.0);
        for (id, before) in &sm.volume_before_m3 {
            if let Some(s) = rep.structures.iter().find(|s| s.id == *id) {
                e0 += (before - s.image_volume_m3).abs();
                e1 += (s.mesh_volume_m3 - s.image_volume_m3).abs();
            }
        }
        println!(
            "{:>5.1} {:>10} {:>9.3} {:>9.3} {:>8.4} {:>9.1} cm3 {:>9.1} cm3",
            h_mm,
            rep.quality.elements,
            plain,
            smooth,
            sm.min_scaled_jacobian_after,
            e0 * 1e6,
            e1 * 1e6
        );
    }
}

/// Route 2: per element size, ungraded and graded (`tet.grading`, default H = 8h, band
/// 3h), the paper's Table 2 columns (elements, nodes, average and minimum in-out ratio,
/// average and worst edge aspect ratio, minimum dihedral angle), wall time (median of 3,
/// one run at 2 mm), peak memory and the structures whose volume is flagged.
fn tet_route(
    labels: &headmodel::image::LabelVolume,
    comp: &headmodel::image::LabelVolume,
    table: &StructureTable,
) {
    println!(
        "\ntet route\n{:>5} {:>6} {:>10} {:>10} {:>8} {:>9} {:>9} {:>8} {:>8} {:>8} {:>8} {:>8}  flagged",
        "h_mm",
        "graded",
        "elements",
        "nodes",
        "shells",
        "time_s",
        "peak_MiB",
        "avgIO",
        "minIO",
        "avgAR",
        "maxAR",
        "minDih"
    );
    for (h_mm, graded) in [2.0, 3.0, 4.0, 6.0, 8.0]
        .into_iter()
        .flat_map(|h| [(h, false), (h, true)])
    {
        let mut opts = MeshOptions::with_element_size(h_mm * 1e-3);
        opts.method = MeshMethod::Tet;
        opts.tet.grading.enabled = graded;
        let _ = std::fs::write("/proc/self/clear_refs", "5");
        let runs = if h_mm <= 2.0 { 1 } else { 3 };
        let mut times = Vec::new();
        let mut last = None;
        for _ in 0..runs {
            let t = Instant::now();
            let r = build_mesh(labels, Some(comp), table, &opts).expect("mesh");
            times.push(t.elapsed().as_secs_f64());
            last = Some(r);
        }
        let peak = peak_mib();
        let (_, rep) = last.expect("runs");
        let q = &rep.quality;
        let t = q.tet.as_ref().expect("tet figures");
        let flagged: Vec<String> = rep
            .flagged()
            .iter()
            .map(|s| format!("{} {:+.0}%", s.key, s.difference_percent))
            .collect();
        println!(
            "{:>5.1} {:>6} {:>10} {:>10} {:>8} {:>9.3} {:>9.0} {:>8.4} {:>8.4} {:>8.4} {:>8.4} {:>8.2}  {}",
            h_mm,
            graded,
            q.elements,
            q.nodes,
            q.shells,
            median(times),
            peak,
            t.avg_in_out_ratio,
            t.min_in_out_ratio,
            q.avg_edge_aspect_ratio,
            q.max_edge_aspect_ratio,
            t.min_dihedral_deg,
            flagged.join(", ")
        );
    }
}
