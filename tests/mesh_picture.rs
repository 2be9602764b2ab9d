//! The mesh PNG (issue 3): cuts of known block meshes, hex and tet, render the expected
//! structure colours at chosen pixels, and the file is a valid PNG of the stated size.

use headmodel::anatomy::StructureTable;
use headmodel::image::{axis_aligned_affine, LabelVolume, Volume};
use headmodel::mesh::{
    build_mesh, rasterise_cut, structure_colour, write_mesh_png, CutPlane, MeshMethod, MeshOptions,
    MeshPicture,
};

const MM: f64 = 1e-3;

fn table() -> StructureTable {
    StructureTable::default_table()
}

fn id(key: &str) -> u8 {
    table().id(key).unwrap()
}

/// 6 × 4 × 4 voxels of 1 mm (centres at integer mm): csf for x < 2.5 mm, soft tissue
/// above, except an empty column at voxel (5, 3, ·).
fn block() -> LabelVolume {
    let mut v = Volume::new([6, 4, 4], axis_aligned_affine([MM; 3], [0.0; 3]), 0u8).unwrap();
    for k in 0..4 {
        for j in 0..4 {
            for i in 0..6 {
                let l = if (i, j) == (5, 3) {
                    0
                } else if i < 3 {
                    id("csf")
                } else {
                    id("soft_tissue")
                };
                v.set(i, j, k, l);
            }
        }
    }
    v
}

fn read_png(p: &std::path::Path) -> (usize, usize, Vec<u8>) {
    let dec = png::Decoder::new(std::io::BufReader::new(std::fs::File::open(p).unwrap()));
    let mut r = dec.read_info().unwrap();
    let mut buf = vec![0u8; r.output_buffer_size().unwrap()];
    let info = r.next_frame(&mut buf).unwrap();
    assert_eq!(info.color_type, png::ColorType::Rgb);
    assert_eq!(info.bit_depth, png::BitDepth::Eight);
    buf.truncate(info.buffer_size());
    (info.width as usize, info.height as usize, buf)
}

fn colour_at(img: &(usize, usize, Vec<u8>), (x, y): (usize, usize)) -> [u8; 3] {
    let o = (y * img.0 + x) * 3;
    [img.2[o], img.2[o + 1], img.2[o + 2]]
}

fn check_block(method: MeshMethod) {
    let v = block();
    let t = table();
    let mut o = MeshOptions::with_element_size(MM);
    o.membranes = Some(Vec::new());
    o.method = method;
    let (mesh, _) = build_mesh(&v, None, &t, &o).unwrap();
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("cut.png");
    // Sagittal x = 1.2 mm (all csf) and axial z = 1.3 mm (csf, soft tissue, the hole);
    // 0.05 mm pixels: 20 pixels per element.
    let planes = [CutPlane::Sagittal(1.2 * MM), CutPlane::Axial(1.3 * MM)];
    let pic: MeshPicture =
        write_mesh_png(&p, &mesh, Some(&t), &planes, Some(0.05 * MM), true).unwrap();
    let img = read_png(&p);
    assert_eq!((img.0, img.1), (pic.width, pic.height));
    let mut want = vec![id("csf"), id("soft_tissue")];
    want.sort_unstable();
    assert_eq!(pic.legend, want);
    let (csf, soft) = (
        structure_colour(Some(&t), id("csf")),
        structure_colour(Some(&t), id("soft_tissue")),
    );
    assert_ne!(csf, soft);
    let shade = |c: [u8; 3]| c.map(|v| (v as f64 * 0.45).round() as u8);
    let (sag, ax) = (&pic.panels[0], &pic.panels[1]);
    // Sagittal: csf at mid-element points (y, z) = (1.3, 2.3) mm and (0.2, 0.7) mm.
    for (y, z) in [(1.3, 2.3), (0.2, 0.7), (2.8, 1.6)] {
        let px = sag.pixel_of([1.2 * MM, y * MM, z * MM]).unwrap();
        let got = colour_at(&img, px);
        assert!(
            got == csf || (method == MeshMethod::Tet && got == shade(csf)),
            "sagittal ({y}, {z}) mm: {got:?}"
        );
    }
    // Axial: csf at x < 2.5 mm, soft tissue beyond, background (white) in the hole
    // (points at least 0.5 mm from an interface, as tet interfaces are snapped planes).
    for (x, y, want) in [
        (0.3, 0.3, csf),
        (1.8, 2.7, csf),
        (3.4, 0.3, soft),
        (4.0, 2.9, soft),
        (5.1, 3.1, [255, 255, 255]),
    ] {
        let px = ax.pixel_of([x * MM, y * MM, 1.3 * MM]).unwrap();
        let got = colour_at(&img, px);
        if method == MeshMethod::Hex {
            assert_eq!(got, want, "axial ({x}, {y}) mm");
        } else {
            // Tetrahedra cut small polygons: the point may lie on a drawn edge.
            assert!(
                got == want || got == shade(want),
                "axial ({x}, {y}) mm: {got:?}"
            );
        }
    }
    if method == MeshMethod::Hex {
        // The element edge x = 2.5 mm is drawn in a shade of one of its two sides.
        let r = &ax.raster;
        let (i, j) = r.pixel_of([2.5 * MM + 1e-9, 1.3 * MM, 1.3 * MM]).unwrap();
        assert!(r.edge[j * r.width + i]);
        let c = colour_at(&img, (ax.x0 + i, ax.y0 + j));
        assert!(c == shade(csf) || c == shade(soft), "{c:?}");
        // Every element crossed by the axial plane is cut once: 23 voxels of the layer.
        assert_eq!(r.elements_cut, 23);
    }
    // A plane beside the mesh is refused, naming the cut.
    let e = write_mesh_png(
        &p,
        &mesh,
        Some(&t),
        &[CutPlane::Axial(9.0 * MM)],
        None,
        true,
    )
    .unwrap_err()
    .to_string();
    assert!(e.contains("axial z = 9.0 mm"), "{e}");
}

#[test]
fn hex_block_renders_structure_colours() {
    check_block(MeshMethod::Hex);
}

#[test]
fn tet_block_renders_structure_colours() {
    check_block(MeshMethod::Tet);
}

#[test]
fn cut_through_a_node_layer_shows_each_element_once() {
    // The plane z = 0.5 mm is a node layer of the voxel mesh: the layer below owns it.
    let v = block();
    let mut o = MeshOptions::with_element_size(MM);
    o.membranes = Some(Vec::new());
    let (mesh, _) = build_mesh(&v, None, &table(), &o).unwrap();
    let p = 0.07 * MM;
    let r = rasterise_cut(&mesh, CutPlane::Axial(0.5 * MM), p).unwrap();
    assert_eq!(r.elements_cut, 23);
    // Area covered: 23 mm² of pixels of p², to within one pixel row along the 20 mm
    // outline.
    let covered = r.structure.iter().filter(|&&s| s != 0).count() as f64;
    let (area, outline) = (23.0 * MM * MM / (p * p), 20.0 * MM / p);
    assert!((covered - area).abs() <= outline, "{covered} vs {area}");
    assert!(rasterise_cut(&mesh, CutPlane::Axial(0.5 * MM), 0.0).is_err());
}

#[test]
fn mesh_command_writes_the_png_and_checks_its_flags() {
    use std::process::Command;
    let dir = tempfile::tempdir().unwrap();
    let (vtu, png_path) = (dir.path().join("h.vtu"), dir.path().join("pics/h.png"));
    let out = Command::new(env!("CARGO_BIN_EXE_headmodel"))
        .args([
            "mesh",
            "--element-size",
            "10mm",
            "--smooth-interfaces",
            "--out",
        ])
        .arg(&vtu)
        .arg("--png")
        .arg(&png_path)
        .arg("--png-axial")
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "{stdout} {}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(stdout.contains("h.png") && vtu.exists(), "{stdout}");
    let img = read_png(&png_path);
    assert!(img.0 > 100 && img.1 > 100);
    // Two panels side by side: the picture is wider than tall.
    assert!(img.0 > img.1, "{} x {}", img.0, img.1);
    // --smooth-interfaces is refused on the tet route, --png-axial without --png by clap.
    for args in [
        &[
            "mesh",
            "--element-size",
            "10mm",
            "--method",
            "tet",
            "--smooth-interfaces",
        ][..],
        &["mesh", "--element-size", "10mm", "--png-axial"][..],
    ] {
        let out = Command::new(env!("CARGO_BIN_EXE_headmodel"))
            .args(args)
            .arg("--out")
            .arg(&vtu)
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(!out.status.success());
        assert!(
            err.contains("--smooth-interfaces") || err.contains("--png"),
            "{err}"
        );
    }
}
