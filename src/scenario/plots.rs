//! PNG figures of a run, drawn by the program (plotters, embedded font): time histories
//! with reference values marked, and injury maps on sagittal and axial cuts.

use std::path::Path;

use plotters::prelude::*;

use super::ScenarioError;
use crate::solver::Mesh;

/// One curve of a line plot.
pub struct Curve<'a> {
    /// Legend label.
    pub label: String,
    /// Values (same length as the time axis), in the plot's display unit.
    pub values: &'a [f64],
}

/// A horizontal reference line (e.g. a literature peak), in the plot's display unit.
pub struct Reference {
    /// Legend label.
    pub label: String,
    /// Value.
    pub value: f64,
    /// Index of the curve whose colour it takes.
    pub curve: usize,
}

const PALETTE: [RGBColor; 8] = [
    RGBColor(31, 119, 180),
    RGBColor(214, 39, 40),
    RGBColor(44, 160, 44),
    RGBColor(255, 127, 14),
    RGBColor(148, 103, 189),
    RGBColor(140, 86, 75),
    RGBColor(227, 119, 194),
    RGBColor(127, 127, 127),
];

fn plot_err(path: &Path, e: impl std::fmt::Display) -> ScenarioError {
    ScenarioError::Plot {
        path: path.to_path_buf(),
        message: e.to_string(),
    }
}

/// Draws `curves` against `time_ms` (ms) as a 1000×620 PNG with a legend; `references`
/// are drawn as dashed-looking thin horizontal lines in their curve's colour.
pub fn line_plot(
    path: &Path,
    title: &str,
    y_label: &str,
    time_ms: &[f64],
    curves: &[Curve<'_>],
    references: &[Reference],
) -> Result<(), ScenarioError> {
    if !crate::plot::ensure_font() {
        return Err(plot_err(path, "the embedded font could not be registered"));
    }
    if time_ms.len() < 2 {
        return Err(plot_err(path, "fewer than 2 output times: nothing to plot"));
    }
    let (x0, x1) = (time_ms[0], *time_ms.last().unwrap_or(&1.0));
    let (mut y0, mut y1) = (f64::INFINITY, f64::NEG_INFINITY);
    for c in curves {
        if c.values.len() != time_ms.len() {
            return Err(plot_err(
                path,
                format!("curve {} has the wrong length", c.label),
            ));
        }
        for &v in c.values.iter().filter(|v| v.is_finite()) {
            y0 = y0.min(v);
            y1 = y1.max(v);
        }
    }
    for r in references {
        y0 = y0.min(r.value);
        y1 = y1.max(r.value);
    }
    if !y0.is_finite() {
        (y0, y1) = (-1.0, 1.0);
    }
    if y1 - y0 < 1e-12 * (1.0 + y1.abs()) {
        y0 -= 1.0;
        y1 += 1.0;
    }
    let pad = 0.06 * (y1 - y0);
    let root = BitMapBackend::new(path, (1000, 620)).into_drawing_area();
    root.fill(&WHITE).map_err(|e| plot_err(path, e))?;
    let mut chart = ChartBuilder::on(&root)
        .caption(title, ("sans-serif", 20))
        .margin(15)
        .x_label_area_size(45)
        .y_label_area_size(80)
        .build_cartesian_2d(x0..x1, (y0 - pad)..(y1 + pad))
        .map_err(|e| plot_err(path, e))?;
    chart
        .configure_mesh()
        .x_desc("time [ms]")
        .y_desc(y_label)
        .label_style(("sans-serif", 15))
        .draw()
        .map_err(|e| plot_err(path, e))?;
    for (i, c) in curves.iter().enumerate() {
        let col = PALETTE[i % PALETTE.len()];
        let pts: Vec<(f64, f64)> = time_ms
            .iter()
            .zip(c.values)
            .filter(|(_, v)| v.is_finite())
            .map(|(&t, &v)| (t, v))
            .collect();
        chart
            .draw_series(LineSeries::new(pts, col.stroke_width(2)))
            .map_err(|e| plot_err(path, e))?
            .label(c.label.clone())
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], col.stroke_width(2)));
    }
    for r in references {
        let col = PALETTE[r.curve % PALETTE.len()];
        // Dashes: short segments along the line.
        let n = 60;
        let dx = (x1 - x0) / n as f64;
        let dashes = (0..n).step_by(2).map(move |k| {
            PathElement::new(
                vec![
                    (x0 + k as f64 * dx, r.value),
                    (x0 + (k as f64 + 1.0) * dx, r.value),
                ],
                col.stroke_width(1),
            )
        });
        chart
            .draw_series(dashes)
            .map_err(|e| plot_err(path, e))?
            .label(r.label.clone())
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 8, y)], col.stroke_width(1)));
    }
    chart
        .configure_series_labels()
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .label_font(("sans-serif", 14))
        .position(SeriesLabelPosition::UpperRight)
        .draw()
        .map_err(|e| plot_err(path, e))?;
    root.present().map_err(|e| plot_err(path, e))
}

/// A cutting plane of an injury map.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Cut {
    /// The sagittal plane x = value (m); the picture's horizontal axis is −y (anterior on
    /// the left, as the paper's Figure 12), vertical z.
    Sagittal(f64),
    /// The axial plane z = value (m); horizontal x, vertical y (anterior up).
    Axial(f64),
}

impl Cut {
    fn name(self) -> String {
        match self {
            Cut::Sagittal(x) => format!("sagittal x = {:.0} mm", x * 1e3),
            Cut::Axial(z) => format!("axial z = {:.0} mm", z * 1e3),
        }
    }
    /// (picture u, picture v upward, depth) of a point.
    fn project(self, p: [f64; 3]) -> (f64, f64, f64) {
        match self {
            Cut::Sagittal(x) => (-p[1], p[2], p[0] - x),
            Cut::Axial(z) => (p[0], p[1], p[2] - z),
        }
    }
}

/// What each solid element shows on a map: 0 outside the map's selection (drawn pale), 1
/// selected and intact (grey), 2 selected and past the threshold (red).
pub type MapClass = u8;

/// Rasterises the cut of the (reference) solver mesh by `cut` at `pixel` m per pixel:
/// returns (width, height, per-pixel element index or `u32::MAX`). A pixel takes the
/// element containing its centre on the plane, by its index in the solver's global order
/// (hexahedra: their axis-aligned box, exact for voxel meshes; tetrahedra, linear then
/// quadratic by their corners: barycentric test).
pub fn rasterise_cut(mesh: &Mesh, cut: Cut, pixel: f64) -> (usize, usize, Vec<u32>) {
    let proj: Vec<(f64, f64, f64)> = mesh.nodes.iter().map(|&p| cut.project(p)).collect();
    let (mut u0, mut u1, mut v0, mut v1) = (
        f64::INFINITY,
        f64::NEG_INFINITY,
        f64::INFINITY,
        f64::NEG_INFINITY,
    );
    for &(u, v, _) in &proj {
        u0 = u0.min(u);
        u1 = u1.max(u);
        v0 = v0.min(v);
        v1 = v1.max(v);
    }
    if !u0.is_finite() {
        return (0, 0, Vec::new());
    }
    let w = ((u1 - u0) / pixel).ceil() as usize + 1;
    let h = ((v1 - v0) / pixel).ceil() as usize + 1;
    let mut img = vec![u32::MAX; w * h];
    let to_px = |u: f64, v: f64| ((u - u0) / pixel, (v1 - v) / pixel);
    let mut visit = |e: usize, nodes: &[u32], inside: &dyn Fn(f64, f64) -> bool| {
        let (mut a, mut b, mut dmin, mut dmax) = (
            f64::INFINITY,
            f64::NEG_INFINITY,
            f64::INFINITY,
            f64::NEG_INFINITY,
        );
        let (mut c, mut d) = (f64::INFINITY, f64::NEG_INFINITY);
        for &n in nodes {
            let (u, v, dep) = proj[n as usize];
            let (x, y) = to_px(u, v);
            a = a.min(x);
            b = b.max(x);
            c = c.min(y);
            d = d.max(y);
            dmin = dmin.min(dep);
            dmax = dmax.max(dep);
        }
        if dmin > 0.0 || dmax <= 0.0 {
            return;
        }
        let (ia, ib) = (a.floor().max(0.0) as usize, (b.ceil() as usize).min(w - 1));
        let (ic, id) = (c.floor().max(0.0) as usize, (d.ceil() as usize).min(h - 1));
        for y in ic..=id {
            for x in ia..=ib {
                let (px, py) = (x as f64 + 0.5, y as f64 + 0.5);
                if px >= a && px < b && py >= c && py < d && inside(px, py) {
                    img[y * w + x] = e as u32;
                }
            }
        }
    };
    for (e, hx) in mesh.hex.iter().enumerate() {
        visit(e, hx, &|_, _| true);
    }
    let nh = mesh.hex.len();
    // Linear tetrahedra, then the quadratic ones by their corners (straight-sided in the
    // reference configuration, so the corner tetrahedron is the element).
    let corners = mesh
        .tet
        .iter()
        .copied()
        .chain(mesh.tet10.iter().map(|q| [q[0], q[1], q[2], q[3]]));
    for (e, t) in corners.enumerate() {
        // Tetrahedron ∩ plane, tested by barycentric coordinates of the pixel's plane point.
        let q: Vec<[f64; 3]> = t
            .iter()
            .map(|&n| {
                let (u, v, dep) = proj[n as usize];
                let (x, y) = to_px(u, v);
                [x, y, dep]
            })
            .collect();
        let inside = |px: f64, py: f64| point_in_tet(&q, [px, py, 0.0]);
        visit(nh + e, &t, &inside);
    }
    (w, h, img)
}

fn point_in_tet(q: &[[f64; 3]], p: [f64; 3]) -> bool {
    use crate::geom::{cross, dot, sub};
    let vol = |a: [f64; 3], b: [f64; 3], c: [f64; 3], d: [f64; 3]| {
        dot(sub(b, a), cross(sub(c, a), sub(d, a)))
    };
    let v = vol(q[0], q[1], q[2], q[3]);
    if v == 0.0 {
        return false;
    }
    let l = [
        vol(p, q[1], q[2], q[3]) / v,
        vol(q[0], p, q[2], q[3]) / v,
        vol(q[0], q[1], p, q[3]) / v,
        vol(q[0], q[1], q[2], p) / v,
    ];
    l.iter().all(|&x| x >= 0.0)
}

/// Draws injury maps: one panel per (criterion, cut), columns the criteria, rows the cuts;
/// `classes[k][e]` is the [`MapClass`] of element `e` for criterion `k`. Pixel size
/// `pixel` m; each panel captioned `criterion — cut`.
pub fn injury_maps(
    path: &Path,
    mesh: &Mesh,
    criteria: &[(&str, &[MapClass])],
    cuts: &[Cut],
    pixel: f64,
) -> Result<(), ScenarioError> {
    if !crate::plot::ensure_font() {
        return Err(plot_err(path, "the embedded font could not be registered"));
    }
    let rasters: Vec<_> = cuts
        .iter()
        .map(|&c| rasterise_cut(mesh, c, pixel))
        .collect();
    let widest = rasters
        .iter()
        .map(|r| r.0.max(r.1))
        .max()
        .unwrap_or(1)
        .max(1);
    let zoom = 340usize.div_ceil(widest).max(1);
    let (gap, caption) = (10usize, 42usize);
    let pw = rasters.iter().map(|r| r.0).max().unwrap_or(0) * zoom;
    let ph = rasters.iter().map(|r| r.1).max().unwrap_or(0) * zoom;
    if pw == 0 || ph == 0 {
        return Err(plot_err(path, "the mesh has no elements on the cut"));
    }
    let width = criteria.len() * (pw + gap) + gap;
    let height = cuts.len() * (ph + caption + gap) + gap + 24;
    let mut rgb = vec![255u8; width * height * 3];
    for (ci, (_, classes)) in criteria.iter().enumerate() {
        for (ri, (w, h, img)) in rasters.iter().enumerate() {
            let (ox, oy) = (
                gap + ci * (pw + gap),
                gap + 24 + ri * (ph + caption + gap) + caption,
            );
            for y in 0..*h {
                for x in 0..*w {
                    let e = img[y * w + x];
                    let col = if e == u32::MAX {
                        [255, 255, 255]
                    } else {
                        match classes.get(e as usize).copied().unwrap_or(0) {
                            0 => [225, 215, 195],
                            1 => [150, 150, 150],
                            _ => [220, 20, 20],
                        }
                    };
                    for dy in 0..zoom {
                        for dx in 0..zoom {
                            let o = ((oy + y * zoom + dy) * width + ox + x * zoom + dx) * 3;
                            rgb[o..o + 3].copy_from_slice(&col);
                        }
                    }
                }
            }
        }
    }
    {
        let root =
            BitMapBackend::with_buffer(&mut rgb, (width as u32, height as u32)).into_drawing_area();
        let style = ("sans-serif", 16).into_font().color(&BLACK);
        root.draw(&Text::new(
            "grey: brain; red: past the threshold at any time; pale: other structures",
            (gap as i32, 4),
            style.clone(),
        ))
        .map_err(|e| plot_err(path, e))?;
        for (ci, (name, _)) in criteria.iter().enumerate() {
            for (ri, cut) in cuts.iter().enumerate() {
                let (ox, oy) = (gap + ci * (pw + gap), gap + 24 + ri * (ph + caption + gap));
                for (k, line) in [name.to_string(), cut.name()].iter().enumerate() {
                    root.draw(&Text::new(
                        line.clone(),
                        (ox as i32, oy as i32 + 2 + 19 * k as i32),
                        style.clone(),
                    ))
                    .map_err(|e| plot_err(path, e))?;
                }
            }
        }
        root.present().map_err(|e| plot_err(path, e))?;
    }
    crate::plot::write_png_rgb(path, &rgb, width, height).map_err(|e| ScenarioError::io(path, e))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn cube_tets() -> Mesh {
        // Unit cube split into 6 tetrahedra around the diagonal 0–6.
        let nodes = vec![
            [0.0, 0.0, 0.0],
            [1.0, 0.0, 0.0],
            [1.0, 1.0, 0.0],
            [0.0, 1.0, 0.0],
            [0.0, 0.0, 1.0],
            [1.0, 0.0, 1.0],
            [1.0, 1.0, 1.0],
            [0.0, 1.0, 1.0],
        ];
        let tet = vec![
            [0, 1, 2, 6],
            [0, 2, 3, 6],
            [0, 3, 7, 6],
            [0, 7, 4, 6],
            [0, 4, 5, 6],
            [0, 5, 1, 6],
        ];
        Mesh {
            nodes,
            hex: vec![],
            hex_material: vec![],
            tet_material: vec![0; tet.len()],
            tet,
            ..Mesh::default()
        }
    }

    #[test]
    fn cut_through_tets_covers_the_square() {
        let m = cube_tets();
        let (w, h, img) = rasterise_cut(&m, Cut::Axial(0.5), 0.05);
        assert_eq!((w, h), (21, 21));
        // Every pixel whose centre lies inside the unit square is covered.
        let covered = img.iter().filter(|&&e| e != u32::MAX).count();
        assert!(covered >= 20 * 20, "{covered}");
        // A plane outside the mesh covers nothing.
        let (_, _, img) = rasterise_cut(&m, Cut::Axial(1.5), 0.05);
        assert!(img.iter().all(|&e| e == u32::MAX));
    }

    #[test]
    fn point_in_tet_is_barycentric() {
        let q = [
            [0.0, 0.0, 0.0],
            [1.0, 0.0, 0.0],
            [0.0, 1.0, 0.0],
            [0.0, 0.0, 1.0],
        ];
        assert!(point_in_tet(&q, [0.2, 0.2, 0.2]));
        assert!(!point_in_tet(&q, [0.5, 0.5, 0.5]));
    }

    #[test]
    fn draws_plots_and_maps() {
        let dir = tempfile::tempdir().unwrap();
        let t = [0.0, 1.0, 2.0];
        let a = [0.0, 2.0, 1.0];
        line_plot(
            &dir.path().join("p.png"),
            "test",
            "pressure [kPa]",
            &t,
            &[Curve {
                label: "a".into(),
                values: &a,
            }],
            &[Reference {
                label: "lit".into(),
                value: 1.5,
                curve: 0,
            }],
        )
        .unwrap();
        let m = cube_tets();
        let cls = [2u8, 1, 1, 0, 1, 2];
        injury_maps(
            &dir.path().join("m.png"),
            &m,
            &[("pressure", &cls)],
            &[Cut::Sagittal(0.5), Cut::Axial(0.5)],
            0.02,
        )
        .unwrap();
        assert!(std::fs::metadata(dir.path().join("m.png")).unwrap().len() > 100);
    }
}
