//! Integration tests of NIfTI-1 I/O and STL import / voxelisation.
//!
//! NIfTI files are built byte by byte here from the documented field offsets of the
//! NIfTI-1 header (nifti1.h), independently of the library's writer.

use std::collections::HashMap;
use std::io::Write;
use std::path::{Path, PathBuf};
use std::time::Instant;

use headmodel::image::{
    axis_aligned_affine, paint_mesh, read_grey, read_labels, read_labels_u16, read_meta, read_stl,
    voxelise, voxelise_with, write_grey, write_labels, write_labels_with, write_stl_binary,
    AffineSource, GreyVolume, ImageError, LabelVolume, MeshError, NiftiWriteOptions, OverwriteRule,
    StlUnits, Transform, TriMesh, Volume, VoxeliseMethod,
};
use nalgebra::{Matrix3, Matrix4, Rotation3, Unit, Vector3};

// ------------------------------------------------------------------------------------------
// An independent NIfTI-1 header writer (offsets from nifti1.h)
// ------------------------------------------------------------------------------------------

#[derive(Clone)]
struct Hdr {
    sizeof_hdr: i32,
    dim: [i16; 8],
    datatype: i16,
    bitpix: i16,
    pixdim: [f32; 8],
    vox_offset: f32,
    scl_slope: f32,
    scl_inter: f32,
    xyzt_units: u8,
    qform_code: i16,
    sform_code: i16,
    quatern: [f32; 3],
    qoffset: [f32; 3],
    srow: [[f32; 4]; 3],
    magic: [u8; 4],
}

impl Hdr {
    fn new(dims: [i16; 3], datatype: i16, bitpix: i16) -> Self {
        Self {
            sizeof_hdr: 348,
            dim: [3, dims[0], dims[1], dims[2], 1, 1, 1, 1],
            datatype,
            bitpix,
            pixdim: [1.0, 1.0, 1.0, 1.0, 0.0, 0.0, 0.0, 0.0],
            vox_offset: 352.0,
            scl_slope: 0.0,
            scl_inter: 0.0,
            xyzt_units: 2,
            qform_code: 0,
            sform_code: 0,
            quatern: [0.0; 3],
            qoffset: [0.0; 3],
            srow: [
                [1.0, 0.0, 0.0, 0.0],
                [0.0, 1.0, 0.0, 0.0],
                [0.0, 0.0, 1.0, 0.0],
            ],
            magic: *b"n+1\0",
        }
    }

    /// 348 header bytes + 4 extension bytes (+ padding up to vox_offset).
    fn bytes(&self, big: bool) -> Vec<u8> {
        let mut h = vec![0u8; 352.max(self.vox_offset as usize)];
        let i16b = |v: i16| {
            if big {
                v.to_be_bytes()
            } else {
                v.to_le_bytes()
            }
        };
        let i32b = |v: i32| {
            if big {
                v.to_be_bytes()
            } else {
                v.to_le_bytes()
            }
        };
        let f32b = |v: f32| {
            if big {
                v.to_be_bytes()
            } else {
                v.to_le_bytes()
            }
        };
        h[0..4].copy_from_slice(&i32b(self.sizeof_hdr));
        for n in 0..8 {
            h[40 + 2 * n..42 + 2 * n].copy_from_slice(&i16b(self.dim[n]));
        }
        h[70..72].copy_from_slice(&i16b(self.datatype));
        h[72..74].copy_from_slice(&i16b(self.bitpix));
        for n in 0..8 {
            h[76 + 4 * n..80 + 4 * n].copy_from_slice(&f32b(self.pixdim[n]));
        }
        h[108..112].copy_from_slice(&f32b(self.vox_offset));
        h[112..116].copy_from_slice(&f32b(self.scl_slope));
        h[116..120].copy_from_slice(&f32b(self.scl_inter));
        h[123] = self.xyzt_units;
        h[252..254].copy_from_slice(&i16b(self.qform_code));
        h[254..256].copy_from_slice(&i16b(self.sform_code));
        for n in 0..3 {
            h[256 + 4 * n..260 + 4 * n].copy_from_slice(&f32b(self.quatern[n]));
            h[268 + 4 * n..272 + 4 * n].copy_from_slice(&f32b(self.qoffset[n]));
        }
        for r in 0..3 {
            for c in 0..4 {
                let o = 280 + 16 * r + 4 * c;
                h[o..o + 4].copy_from_slice(&f32b(self.srow[r][c]));
            }
        }
        h[344..348].copy_from_slice(&self.magic);
        h
    }
}

fn put(dir: &Path, name: &str, bytes: &[u8]) -> PathBuf {
    let p = dir.join(name);
    std::fs::write(&p, bytes).unwrap();
    p
}

fn nifti_reason(e: ImageError) -> String {
    match e {
        ImageError::Nifti { reason, .. } => reason,
        other => panic!("expected ImageError::Nifti, got {other:?}"),
    }
}

fn rd_i16(b: &[u8], o: usize) -> i16 {
    i16::from_le_bytes([b[o], b[o + 1]])
}
fn rd_i32(b: &[u8], o: usize) -> i32 {
    i32::from_le_bytes([b[o], b[o + 1], b[o + 2], b[o + 3]])
}
fn rd_f32(b: &[u8], o: usize) -> f32 {
    f32::from_le_bytes([b[o], b[o + 1], b[o + 2], b[o + 3]])
}

fn max_diff(a: &Matrix4<f64>, b: &Matrix4<f64>) -> f64 {
    (a - b).abs().max()
}

// ------------------------------------------------------------------------------------------
// NIfTI reading against hand-built files
// ------------------------------------------------------------------------------------------

#[test]
fn reads_hand_built_uint8_with_sform() {
    let dir = tempfile::tempdir().unwrap();
    let mut h = Hdr::new([3, 2, 2], 2, 8);
    h.sform_code = 4;
    h.srow = [
        [2.0, 0.0, 0.0, -90.0],
        [0.0, 3.0, 0.0, -126.0],
        [0.0, 0.0, 4.0, -72.0],
    ];
    let mut b = h.bytes(false);
    b.extend(0u8..12);
    let p = put(dir.path(), "a.nii", &b);
    let v = read_labels(&p).unwrap();
    assert_eq!(v.dims(), [3, 2, 2]);
    // x fastest: value = i + 3·(j + 2·k).
    assert_eq!(v.at(2, 1, 1), 11);
    assert_eq!(v.at(1, 0, 1), 7);
    let want = Matrix4::new(
        2e-3, 0.0, 0.0, -0.090, 0.0, 3e-3, 0.0, -0.126, 0.0, 0.0, 4e-3, -0.072, 0.0, 0.0, 0.0, 1.0,
    );
    assert!(max_diff(v.affine(), &want) < 1e-12);
    let m = read_meta(&p).unwrap();
    assert_eq!((m.sform_code, m.qform_code), (4, 0));
    assert_eq!(m.affine_source, AffineSource::Sform);
    assert!(!m.big_endian);
    assert_eq!(
        m.write_options(),
        NiftiWriteOptions {
            sform_code: 4,
            qform_code: 2
        }
    );
}

#[test]
fn reads_big_endian_int16_with_qform() {
    // 90° about z: quaternion (b, c, d) = (0, 0, sin 45°); qfac = -1 flips the k axis.
    let dir = tempfile::tempdir().unwrap();
    let mut h = Hdr::new([2, 2, 2], 4, 16);
    h.qform_code = 1;
    h.quatern = [0.0, 0.0, std::f32::consts::FRAC_1_SQRT_2];
    h.qoffset = [10.0, 20.0, 30.0];
    h.pixdim = [-1.0, 1.0, 2.0, 3.0, 0.0, 0.0, 0.0, 0.0];
    let mut b = h.bytes(true);
    let vals: [i16; 8] = [0, 1, 2, 3, 250, 5, 6, 7];
    for v in vals {
        b.extend_from_slice(&v.to_be_bytes());
    }
    let p = put(dir.path(), "be.nii", &b);
    let v = read_labels(&p).unwrap();
    assert_eq!(v.data(), &[0, 1, 2, 3, 250, 5, 6, 7]);
    assert!(read_meta(&p).unwrap().big_endian);
    // R = [[0,-1,0],[1,0,0],[0,0,1]], columns scaled by (1, 2, -3) mm.
    let want = Matrix4::new(
        0.0, -2e-3, 0.0, 0.010, 1e-3, 0.0, 0.0, 0.020, 0.0, 0.0, -3e-3, 0.030, 0.0, 0.0, 0.0, 1.0,
    );
    assert!(max_diff(v.affine(), &want) < 1e-9, "{}", v.affine());
    assert_eq!(read_meta(&p).unwrap().affine_source, AffineSource::Qform);
    let g = read_grey(&p).unwrap();
    assert_eq!(g.at(0, 0, 1), 250.0);
}

#[test]
fn pixdim_method_and_units() {
    let dir = tempfile::tempdir().unwrap();
    let mut h = Hdr::new([1, 1, 2], 2, 8);
    h.pixdim = [1.0, 0.5, 0.25, 2.0, 0.0, 0.0, 0.0, 0.0];
    let mut b = h.bytes(false);
    b.extend([1, 2]);
    let v = read_labels(put(dir.path(), "m1.nii", &b)).unwrap();
    assert_eq!(
        v.affine(),
        &axis_aligned_affine([0.5e-3, 0.25e-3, 2e-3], [0.0; 3])
    );
    // The same in micrometres (xyzt_units = 3) and metres (1).
    h.xyzt_units = 3;
    let mut b = h.bytes(false);
    b.extend([1, 2]);
    let v = read_labels(put(dir.path(), "um.nii", &b)).unwrap();
    assert!((v.spacing()[2] - 2e-6).abs() < 1e-18);
    h.xyzt_units = 1;
    let mut b = h.bytes(false);
    b.extend([1, 2]);
    let v = read_labels(put(dir.path(), "m.nii", &b)).unwrap();
    assert!((v.spacing()[0] - 0.5).abs() < 1e-15);
}

#[test]
fn label_range_and_integrality() {
    let dir = tempfile::tempdir().unwrap();
    // int16 with 300: fine for u16 labels, an error for u8 labels naming value and type.
    let mut b = Hdr::new([2, 1, 1], 4, 16).bytes(false);
    b.extend_from_slice(&7i16.to_le_bytes());
    b.extend_from_slice(&300i16.to_le_bytes());
    let p = put(dir.path(), "big.nii", &b);
    let r = nifti_reason(read_labels(&p).unwrap_err());
    assert!(
        r.contains("300") && r.contains("int16") && r.contains("(1, 0, 0)"),
        "{r}"
    );
    assert_eq!(read_labels_u16(&p).unwrap().data(), &[7, 300]);
    // Negative int32.
    let mut b = Hdr::new([1, 1, 1], 8, 32).bytes(false);
    b.extend_from_slice(&(-1i32).to_le_bytes());
    let r = nifti_reason(read_labels(put(dir.path(), "neg.nii", &b)).unwrap_err());
    assert!(r.contains("-1") && r.contains("int32"), "{r}");
    // float32: integral ok, 2.5 rejected.
    let mut b = Hdr::new([2, 1, 1], 16, 32).bytes(false);
    b.extend_from_slice(&3.0f32.to_le_bytes());
    b.extend_from_slice(&255.0f32.to_le_bytes());
    assert_eq!(
        read_labels(put(dir.path(), "f.nii", &b)).unwrap().data(),
        &[3, 255]
    );
    let mut b = Hdr::new([1, 1, 1], 16, 32).bytes(false);
    b.extend_from_slice(&2.5f32.to_le_bytes());
    let r = nifti_reason(read_labels(put(dir.path(), "f2.nii", &b)).unwrap_err());
    assert!(r.contains("2.5") && r.contains("float32"), "{r}");
    // float64 NaN rejected as label.
    let mut b = Hdr::new([1, 1, 1], 64, 64).bytes(false);
    b.extend_from_slice(&f64::NAN.to_le_bytes());
    let r = nifti_reason(read_labels(put(dir.path(), "nan.nii", &b)).unwrap_err());
    assert!(r.contains("NaN"), "{r}");
}

#[test]
fn grey_applies_scaling_for_every_datatype() {
    let dir = tempfile::tempdir().unwrap();
    // stored 10 → 0.5·10 + 1 = 6, for each integer/float type.
    let cases: Vec<(i16, i16, Vec<u8>)> = vec![
        (2, 8, vec![10]),
        (256, 8, vec![10]),
        (4, 16, 10i16.to_le_bytes().to_vec()),
        (512, 16, 10u16.to_le_bytes().to_vec()),
        (8, 32, 10i32.to_le_bytes().to_vec()),
        (768, 32, 10u32.to_le_bytes().to_vec()),
        (1024, 64, 10i64.to_le_bytes().to_vec()),
        (1280, 64, 10u64.to_le_bytes().to_vec()),
        (16, 32, 10f32.to_le_bytes().to_vec()),
        (64, 64, 10f64.to_le_bytes().to_vec()),
    ];
    for (dt, bp, data) in cases {
        let mut h = Hdr::new([1, 1, 1], dt, bp);
        h.scl_slope = 0.5;
        h.scl_inter = 1.0;
        let mut b = h.bytes(false);
        b.extend(&data);
        let g = read_grey(put(dir.path(), &format!("s{dt}.nii"), &b)).unwrap();
        assert_eq!(g.data(), &[6.0], "datatype {dt}");
    }
    // int8 −3, no scaling (slope 0).
    let mut b = Hdr::new([1, 1, 1], 256, 8).bytes(false);
    b.push((-3i8) as u8);
    assert_eq!(
        read_grey(put(dir.path(), "i8.nii", &b)).unwrap().data(),
        &[-3.0]
    );
}

#[test]
fn accepts_4d_with_one_volume_and_5d_trailing_ones() {
    let dir = tempfile::tempdir().unwrap();
    let mut h = Hdr::new([2, 1, 1], 2, 8);
    h.dim = [4, 2, 1, 1, 1, 1, 1, 1];
    let mut b = h.bytes(false);
    b.extend([4, 5]);
    assert_eq!(
        read_labels(put(dir.path(), "4d.nii", &b)).unwrap().data(),
        &[4, 5]
    );
    h.dim = [5, 2, 1, 1, 1, 1, 1, 1];
    let mut b = h.bytes(false);
    b.extend([4, 5]);
    assert_eq!(
        read_labels(put(dir.path(), "5d.nii", &b)).unwrap().dims(),
        [2, 1, 1]
    );
}

#[test]
fn nifti_errors_are_reported_not_panics() {
    let dir = tempfile::tempdir().unwrap();
    let good = {
        let mut b = Hdr::new([2, 2, 2], 2, 8).bytes(false);
        b.extend([0u8; 8]);
        b
    };
    assert!(read_labels(put(dir.path(), "ok.nii", &good)).is_ok());

    // Missing file → Io.
    match read_labels(dir.path().join("none.nii")) {
        Err(ImageError::Io { path, .. }) => assert!(path.ends_with("none.nii")),
        other => panic!("{other:?}"),
    }
    // Bad magic.
    let mut b = good.clone();
    b[344..348].copy_from_slice(b"abcd");
    let r = nifti_reason(read_labels(put(dir.path(), "magic.nii", &b)).unwrap_err());
    assert!(r.contains("magic"), "{r}");
    // Truncated header.
    let r = nifti_reason(read_labels(put(dir.path(), "th.nii", &good[..200])).unwrap_err());
    assert!(r.contains("truncated header") && r.contains("200"), "{r}");
    // Empty file.
    let r = nifti_reason(read_labels(put(dir.path(), "empty.nii", &[])).unwrap_err());
    assert!(r.contains("empty"), "{r}");
    // Truncated data (needs 352 + 8).
    let r = nifti_reason(read_labels(put(dir.path(), "td.nii", &good[..357])).unwrap_err());
    assert!(
        r.contains("truncated data") && r.contains("360") && r.contains("357"),
        "{r}"
    );
    let r = nifti_reason(read_grey(put(dir.path(), "td2.nii", &good[..357])).unwrap_err());
    assert!(r.contains("truncated data"), "{r}");

    let with = |f: &dyn Fn(&mut Hdr)| {
        let mut h = Hdr::new([2, 2, 2], 2, 8);
        f(&mut h);
        let mut b = h.bytes(false);
        b.extend([0u8; 64]);
        b
    };
    let cases: Vec<(&str, Vec<u8>, &str)> = vec![
        ("2d", with(&|h| h.dim[0] = 2), "dim[0] = 2"),
        (
            "4d",
            with(&|h| {
                h.dim[0] = 4;
                h.dim[4] = 2
            }),
            "dim[4] = 2",
        ),
        ("zero", with(&|h| h.dim[2] = 0), "dim[2] = 0"),
        ("negative", with(&|h| h.dim[3] = -4), "dim[3] = -4"),
        (
            "complex",
            with(&|h| {
                h.datatype = 32;
                h.bitpix = 64
            }),
            "complex64",
        ),
        (
            "rgb",
            with(&|h| {
                h.datatype = 128;
                h.bitpix = 24
            }),
            "RGB24",
        ),
        ("pixdim0", with(&|h| h.pixdim[2] = 0.0), "pixdim[2] = 0"),
        (
            "pixdimnan",
            with(&|h| h.pixdim[1] = f32::NAN),
            "pixdim[1] = NaN",
        ),
        ("voxoff", with(&|h| h.vox_offset = 100.0), "vox_offset"),
        ("sizeof", with(&|h| h.sizeof_hdr = 540), "sizeof_hdr"),
        ("ni1", with(&|h| h.magic = *b"ni1\0"), "two-file"),
        (
            "singular",
            with(&|h| {
                h.sform_code = 1;
                h.srow[2] = [0.0; 4];
            }),
            "singular",
        ),
    ];
    for (name, bytes, want) in cases {
        let p = put(dir.path(), &format!("{name}.nii"), &bytes);
        let r = nifti_reason(read_labels(&p).unwrap_err());
        assert!(r.contains(want), "{name}: {r}");
        assert!(read_grey(&p).is_err(), "{name}");
    }
    // With an sform, a zero pixdim is irrelevant.
    let b = with(&|h| {
        h.pixdim[2] = 0.0;
        h.sform_code = 2;
    });
    assert!(read_labels(put(dir.path(), "pixsform.nii", &b)).is_ok());

    // NIfTI-2, gzip content without .gz, and an unwritable path.
    let mut n2 = vec![0u8; 600];
    n2[0..4].copy_from_slice(&540i32.to_le_bytes());
    n2[4..8].copy_from_slice(b"n+2\0");
    let r = nifti_reason(read_labels(put(dir.path(), "n2.nii", &n2)).unwrap_err());
    assert!(r.contains("NIfTI-2"), "{r}");
    let mut enc = flate2::write::GzEncoder::new(Vec::new(), flate2::Compression::default());
    enc.write_all(&good).unwrap();
    let r = nifti_reason(
        read_labels(put(dir.path(), "hidden.nii", &enc.finish().unwrap())).unwrap_err(),
    );
    assert!(r.contains("gzip-compressed"), "{r}");
    let v = LabelVolume::new([1, 1, 1], axis_aligned_affine([1e-3; 3], [0.0; 3]), 0).unwrap();
    assert!(matches!(
        write_labels(dir.path().join("no/such/dir.nii"), &v),
        Err(ImageError::Io { .. })
    ));

    // Corrupt gzip: garbage, and a valid stream cut short.
    let r =
        nifti_reason(read_labels(put(dir.path(), "bad.nii.gz", b"not gzip at all")).unwrap_err());
    assert!(r.contains("gzip"), "{r}");
    let mut enc = flate2::write::GzEncoder::new(Vec::new(), flate2::Compression::default());
    enc.write_all(&good).unwrap();
    let gz = enc.finish().unwrap();
    assert_eq!(
        read_labels(put(dir.path(), "good.nii.gz", &gz))
            .unwrap()
            .dims(),
        [2, 2, 2]
    );
    let r = read_labels(put(dir.path(), "cut.nii.gz", &gz[..gz.len() - 12])).unwrap_err();
    let r = nifti_reason(r);
    assert!(r.contains("gzip") || r.contains("truncated"), "{r}");
}

// ------------------------------------------------------------------------------------------
// NIfTI writing
// ------------------------------------------------------------------------------------------

/// An oblique affine: rotation 30° about (1, 2, 3) with a reflection of the j axis, spacing
/// (1, 0.5, 2) mm, origin at f32-representable millimetres.
fn oblique_affine() -> Matrix4<f64> {
    let r = Rotation3::from_axis_angle(
        &Unit::new_normalize(Vector3::new(1.0, 2.0, 3.0)),
        30f64.to_radians(),
    );
    let m = r.matrix() * Matrix3::from_diagonal(&Vector3::new(1e-3, -0.5e-3, 2e-3));
    let mut a = Matrix4::identity();
    a.fixed_view_mut::<3, 3>(0, 0).copy_from(&m);
    a[(0, 3)] = -0.090_5;
    a[(1, 3)] = -0.126_25;
    a[(2, 3)] = -0.072;
    a
}

#[test]
fn writer_header_bytes_at_documented_offsets() {
    let dir = tempfile::tempdir().unwrap();
    let a = axis_aligned_affine([1e-3, 2e-3, 0.5e-3], [-0.09, -0.126, -0.072]);
    let mut v = LabelVolume::new([4, 3, 2], a, 0).unwrap();
    v.set(3, 2, 1, 9);
    let p = dir.path().join("w.nii");
    write_labels(&p, &v).unwrap();
    let b = std::fs::read(&p).unwrap();
    assert_eq!(b.len(), 352 + 24);
    assert_eq!(rd_i32(&b, 0), 348);
    let dim: Vec<i16> = (0..8).map(|n| rd_i16(&b, 40 + 2 * n)).collect();
    assert_eq!(dim, [3, 4, 3, 2, 1, 1, 1, 1]);
    assert_eq!(rd_i16(&b, 68), 1002); // intent: label
    assert_eq!(rd_i16(&b, 70), 2); // uint8
    assert_eq!(rd_i16(&b, 72), 8);
    assert_eq!(rd_f32(&b, 76), 1.0); // qfac
    assert_eq!(rd_f32(&b, 80), 1.0);
    assert_eq!(rd_f32(&b, 84), 2.0);
    assert_eq!(rd_f32(&b, 88), 0.5);
    assert_eq!(rd_f32(&b, 108), 352.0);
    assert_eq!(rd_f32(&b, 112), 1.0);
    assert_eq!(rd_f32(&b, 116), 0.0);
    assert_eq!(b[123], 2); // mm
    assert_eq!(rd_i16(&b, 252), 2);
    assert_eq!(rd_i16(&b, 254), 2);
    assert_eq!(
        [rd_f32(&b, 256), rd_f32(&b, 260), rd_f32(&b, 264)],
        [0.0; 3]
    );
    assert_eq!(
        [rd_f32(&b, 268), rd_f32(&b, 272), rd_f32(&b, 276)],
        [-90.0, -126.0, -72.0]
    );
    assert_eq!(
        (0..4).map(|c| rd_f32(&b, 280 + 4 * c)).collect::<Vec<_>>(),
        [1.0, 0.0, 0.0, -90.0]
    );
    assert_eq!(
        (0..4).map(|c| rd_f32(&b, 296 + 4 * c)).collect::<Vec<_>>(),
        [0.0, 2.0, 0.0, -126.0]
    );
    assert_eq!(
        (0..4).map(|c| rd_f32(&b, 312 + 4 * c)).collect::<Vec<_>>(),
        [0.0, 0.0, 0.5, -72.0]
    );
    assert_eq!(&b[344..348], b"n+1\0");
    assert_eq!(b[352 + 3 + 4 * (2 + 3)], 9);
    assert_eq!(b.iter().skip(352).filter(|&&x| x != 0).count(), 1);

    // Explicit codes, and grey = float32.
    let g = v.map(|&x| x as f32 * 0.25);
    let pg = dir.path().join("g.nii");
    write_grey(&pg, &g).unwrap();
    let b = std::fs::read(&pg).unwrap();
    assert_eq!((rd_i16(&b, 70), rd_i16(&b, 72)), (16, 32));
    assert_eq!(rd_f32(&b, 352 + 4 * 23), 2.25);
    let pc = dir.path().join("c.nii");
    write_labels_with(
        &pc,
        &v,
        NiftiWriteOptions {
            sform_code: 4,
            qform_code: 1,
        },
    )
    .unwrap();
    let b = std::fs::read(&pc).unwrap();
    assert_eq!((rd_i16(&b, 252), rd_i16(&b, 254)), (1, 4));
    assert!(write_labels_with(
        dir.path().join("x.nii"),
        &v,
        NiftiWriteOptions {
            sform_code: 7,
            qform_code: 1
        }
    )
    .is_err());
}

#[test]
fn round_trip_oblique_reflected_labels_and_grey() {
    let dir = tempfile::tempdir().unwrap();
    let a = oblique_affine();
    let dims = [5, 4, 3];
    let data: Vec<u8> = (0..60).map(|n| (n * 7 % 256) as u8).collect();
    let v = Volume::from_vec(dims, a, data).unwrap();
    for name in ["l.nii", "l.nii.gz"] {
        let p = dir.path().join(name);
        write_labels(&p, &v).unwrap();
        let r = read_labels(&p).unwrap();
        assert_eq!(r.data(), v.data());
        assert!(max_diff(r.affine(), &a) < 1e-9, "{name}: {}", r.affine());
        // The qform alone (sform_code zeroed) gives the same affine: it carries the
        // reflection in qfac.
        if name == "l.nii" {
            let mut b = std::fs::read(&p).unwrap();
            assert_eq!(rd_f32(&b, 76), -1.0);
            b[254..256].copy_from_slice(&0i16.to_le_bytes());
            let q = read_labels(put(dir.path(), "q.nii", &b)).unwrap();
            assert_eq!(
                read_meta(dir.path().join("q.nii")).unwrap().affine_source,
                AffineSource::Qform
            );
            assert!(max_diff(q.affine(), &a) < 1e-9, "{}", q.affine());
        }
    }
    let g: GreyVolume = v.map(|&x| x as f32 * 1.5 - 3.25);
    let p = dir.path().join("g.nii.gz");
    write_grey(&p, &g).unwrap();
    let r = read_grey(&p).unwrap();
    assert_eq!(r.data(), g.data());
    assert!(max_diff(r.affine(), &a) < 1e-9);
    // A gzip file really is gzip.
    assert_eq!(&std::fs::read(&p).unwrap()[..2], &[0x1f, 0x8b]);
}

// ------------------------------------------------------------------------------------------
// STL helpers
// ------------------------------------------------------------------------------------------

/// Axis-aligned box [lo, hi], 12 outward triangles.
fn box_mesh(lo: [f64; 3], hi: [f64; 3]) -> TriMesh {
    let mut vertices = Vec::new();
    for n in 0..8 {
        vertices.push([
            if n & 1 == 0 { lo[0] } else { hi[0] },
            if n & 2 == 0 { lo[1] } else { hi[1] },
            if n & 4 == 0 { lo[2] } else { hi[2] },
        ]);
    }
    let quads = [
        [0, 2, 3, 1], // z = lo (normal −z)
        [4, 5, 7, 6], // z = hi
        [0, 1, 5, 4], // y = lo
        [2, 6, 7, 3], // y = hi
        [0, 4, 6, 2], // x = lo
        [1, 3, 7, 5], // x = hi
    ];
    let mut triangles = Vec::new();
    for q in quads {
        triangles.push([q[0], q[1], q[2]]);
        triangles.push([q[0], q[2], q[3]]);
    }
    TriMesh {
        vertices,
        triangles,
    }
}

/// Icosphere: icosahedron subdivided `levels` times (20·4^levels triangles), radius `r`.
fn icosphere(levels: u32, r: f64, c: [f64; 3]) -> TriMesh {
    let t = (1.0 + 5f64.sqrt()) / 2.0;
    let mut v: Vec<[f64; 3]> = vec![
        [-1.0, t, 0.0],
        [1.0, t, 0.0],
        [-1.0, -t, 0.0],
        [1.0, -t, 0.0],
        [0.0, -1.0, t],
        [0.0, 1.0, t],
        [0.0, -1.0, -t],
        [0.0, 1.0, -t],
        [t, 0.0, -1.0],
        [t, 0.0, 1.0],
        [-t, 0.0, -1.0],
        [-t, 0.0, 1.0],
    ];
    let mut f: Vec<[u32; 3]> = vec![
        [0, 11, 5],
        [0, 5, 1],
        [0, 1, 7],
        [0, 7, 10],
        [0, 10, 11],
        [1, 5, 9],
        [5, 11, 4],
        [11, 10, 2],
        [10, 7, 6],
        [7, 1, 8],
        [3, 9, 4],
        [3, 4, 2],
        [3, 2, 6],
        [3, 6, 8],
        [3, 8, 9],
        [4, 9, 5],
        [2, 4, 11],
        [6, 2, 10],
        [8, 6, 7],
        [9, 8, 1],
    ];
    let norm = |p: [f64; 3]| {
        let n = (p[0] * p[0] + p[1] * p[1] + p[2] * p[2]).sqrt();
        [p[0] / n, p[1] / n, p[2] / n]
    };
    for p in &mut v {
        *p = norm(*p);
    }
    for _ in 0..levels {
        let mut mid: HashMap<(u32, u32), u32> = HashMap::new();
        let mut nf = Vec::with_capacity(f.len() * 4);
        for tri in &f {
            let mut m = [0u32; 3];
            for e in 0..3 {
                let (a, b) = (tri[e], tri[(e + 1) % 3]);
                let key = (a.min(b), a.max(b));
                m[e] = *mid.entry(key).or_insert_with(|| {
                    let (pa, pb) = (v[a as usize], v[b as usize]);
                    v.push(norm([pa[0] + pb[0], pa[1] + pb[1], pa[2] + pb[2]]));
                    (v.len() - 1) as u32
                });
            }
            nf.push([tri[0], m[0], m[2]]);
            nf.push([tri[1], m[1], m[0]]);
            nf.push([tri[2], m[2], m[1]]);
            nf.push([m[0], m[1], m[2]]);
        }
        f = nf;
    }
    TriMesh {
        vertices: v
            .iter()
            .map(|p| [c[0] + r * p[0], c[1] + r * p[1], c[2] + r * p[2]])
            .collect(),
        triangles: f,
    }
}

/// Same triangles with the same corner coordinates, whatever the vertex numbering.
fn same_geometry(a: &TriMesh, b: &TriMesh) -> bool {
    a.triangles.len() == b.triangles.len()
        && a.triangles.iter().zip(&b.triangles).all(|(ta, tb)| {
            (0..3).all(|c| a.vertices[ta[c] as usize] == b.vertices[tb[c] as usize])
        })
}

fn stl_reason(e: ImageError) -> String {
    match e {
        ImageError::Stl { reason, .. } => reason,
        other => panic!("expected ImageError::Stl, got {other:?}"),
    }
}

fn ascii_stl(mesh: &TriMesh) -> String {
    let mut s = String::from("solid test part\n");
    for t in &mesh.triangles {
        s.push_str("  facet normal 0 0 0\n    outer loop\n");
        for &v in t {
            let p = mesh.vertices[v as usize];
            s.push_str(&format!("      vertex {:e} {:e} {:e}\n", p[0], p[1], p[2]));
        }
        s.push_str("    endloop\n  endfacet\n");
    }
    s.push_str("endsolid test part\n");
    s
}

fn count(mask: &Volume<bool>) -> usize {
    mask.count(true)
}

/// A 1 mm grid of `n` voxels per axis with voxel (0,0,0) at `origin_mm`.
fn grid(n: [usize; 3], origin_mm: [f64; 3]) -> LabelVolume {
    LabelVolume::new(
        n,
        axis_aligned_affine([1e-3; 3], origin_mm.map(|x| x * 1e-3)),
        0,
    )
    .unwrap()
}

// ------------------------------------------------------------------------------------------
// STL reading and writing
// ------------------------------------------------------------------------------------------

#[test]
fn ascii_and_binary_read_the_same_mesh() {
    let dir = tempfile::tempdir().unwrap();
    let m = icosphere(1, 8.0, [1.0, 2.0, 3.0]);
    // Round to f32 so that the ASCII text and the binary floats agree exactly.
    let m = TriMesh {
        vertices: m
            .vertices
            .iter()
            .map(|p| p.map(|c| c as f32 as f64))
            .collect(),
        triangles: m.triangles,
    };
    let pa = put(dir.path(), "a.stl", ascii_stl(&m).as_bytes());
    let pb = dir.path().join("b.stl");
    write_stl_binary(&pb, &m).unwrap();
    let a = read_stl(&pa).unwrap();
    let b = read_stl(&pb).unwrap();
    assert_eq!(a, b);
    // Welding recovered the shared vertices (icosphere level 1: 42 vertices, 80 faces).
    assert_eq!((a.vertices.len(), a.triangles.len()), (42, 80));
    assert!(same_geometry(&a, &m));
    assert!(a.check_closed().is_ok());
    let bytes = std::fs::read(&pb).unwrap();
    assert_eq!(bytes.len(), 84 + 50 * 80);
    assert!(!bytes.starts_with(b"solid"));
}

#[test]
fn binary_stl_whose_header_starts_with_solid() {
    let dir = tempfile::tempdir().unwrap();
    let m = box_mesh([0.0; 3], [1.0, 2.0, 3.0]);
    let pb = dir.path().join("b.stl");
    write_stl_binary(&pb, &m).unwrap();
    let mut bytes = std::fs::read(&pb).unwrap();
    bytes[..80].fill(b' ');
    bytes[..20].copy_from_slice(b"solid exported by X ");
    let p = put(dir.path(), "solid.stl", &bytes);
    let r = read_stl(&p).unwrap();
    assert!(same_geometry(&r, &m));
    assert_eq!(r.vertices.len(), 8);
    assert!((r.signed_volume() - 6.0).abs() < 1e-12);
}

#[test]
fn stl_read_errors() {
    let dir = tempfile::tempdir().unwrap();
    let r = stl_reason(read_stl(put(dir.path(), "e.stl", b"")).unwrap_err());
    assert!(r.contains("empty"), "{r}");
    assert!(matches!(
        read_stl(dir.path().join("missing.stl")),
        Err(ImageError::Io { .. })
    ));
    // Truncated binary.
    let m = box_mesh([0.0; 3], [1.0; 3]);
    let pb = dir.path().join("b.stl");
    write_stl_binary(&pb, &m).unwrap();
    let bytes = std::fs::read(&pb).unwrap();
    let r = stl_reason(read_stl(put(dir.path(), "t.stl", &bytes[..bytes.len() - 30])).unwrap_err());
    assert!(r.contains("truncated") && r.contains("12 triangles"), "{r}");
    let r = stl_reason(read_stl(put(dir.path(), "short.stl", &bytes[..50])).unwrap_err());
    assert!(r.contains("too short"), "{r}");
    // Binary with zero triangles.
    let r = stl_reason(read_stl(put(dir.path(), "z.stl", &[0u8; 84])).unwrap_err());
    assert!(r.contains("no triangles"), "{r}");
    // NaN coordinate in ASCII and binary.
    let txt = ascii_stl(&m).replacen("vertex 0e0", "vertex NaN", 1);
    let r = stl_reason(read_stl(put(dir.path(), "nan.stl", txt.as_bytes())).unwrap_err());
    assert!(r.contains("non-finite") && r.contains("facet 0"), "{r}");
    let mut nb = bytes.clone();
    nb[84 + 12..84 + 16].copy_from_slice(&f32::INFINITY.to_le_bytes());
    let r = stl_reason(read_stl(put(dir.path(), "inf.stl", &nb)).unwrap_err());
    assert!(r.contains("non-finite"), "{r}");
    // Malformed ASCII: a quad, a bad number, truncation.
    let quad = "solid q\nfacet normal 0 0 1\nouter loop\nvertex 0 0 0\nvertex 1 0 0\nvertex 1 1 0\nvertex 0 1 0\nendloop\nendfacet\nendsolid q\n";
    let r = stl_reason(read_stl(put(dir.path(), "q.stl", quad.as_bytes())).unwrap_err());
    assert!(r.contains("line 8") && r.contains("4 vertices"), "{r}");
    let bad = "solid q\nfacet normal 0 0 1\nouter loop\nvertex 0 x 0\n";
    let r = stl_reason(read_stl(put(dir.path(), "x.stl", bad.as_bytes())).unwrap_err());
    assert!(r.contains("line 4"), "{r}");
    let cut = "solid q\nfacet normal 0 0 1\nouter loop\nvertex 0 0 0\n";
    let r = stl_reason(read_stl(put(dir.path(), "c.stl", cut.as_bytes())).unwrap_err());
    assert!(r.contains("ends inside a facet"), "{r}");
}

#[test]
fn mesh_validation() {
    assert_eq!(TriMesh::default().check_closed(), Err(MeshError::Empty));
    let closed = box_mesh([0.0; 3], [1.0; 3]);
    assert!(closed.check_closed().is_ok());
    // Open: one triangle removed → 3 boundary edges.
    let mut open = closed.clone();
    open.triangles.remove(0);
    match open.check_closed() {
        Err(MeshError::NotClosed {
            boundary_edges,
            non_manifold_edges,
            example,
        }) => {
            assert_eq!((boundary_edges, non_manifold_edges), (3, 0));
            // The example edge is one of the removed triangle's edges (on z = 0).
            assert!(example[0][2] == 0.0 && example[1][2] == 0.0);
        }
        other => panic!("{other:?}"),
    }
    let e = voxelise(&open, &grid([4, 4, 4], [0.0; 3])).unwrap_err();
    let r = stl_reason(e);
    assert!(
        r.contains("not closed") && r.contains("3 boundary edges"),
        "{r}"
    );
    // Non-manifold: a triangle duplicated.
    let mut nm = closed.clone();
    nm.triangles.push(nm.triangles[0]);
    assert!(matches!(
        nm.check_closed(),
        Err(MeshError::NotClosed {
            non_manifold_edges: 3,
            ..
        })
    ));
    // NaN vertex.
    let mut nan = closed.clone();
    nan.vertices[5][1] = f64::NAN;
    assert!(matches!(
        nan.check_closed(),
        Err(MeshError::NonFinite { vertex: 5, .. })
    ));
    // Bad index.
    let mut bi = closed.clone();
    bi.triangles[3][1] = 99;
    assert!(matches!(
        bi.check_closed(),
        Err(MeshError::BadIndex {
            triangle: 3,
            index: 99,
            ..
        })
    ));
    // Degenerate triangles: one with a repeated vertex, one with collinear vertices.
    let mut dg = closed.clone();
    dg.vertices.push([0.5, 0.0, 0.0]);
    dg.triangles.push([0, 0, 1]);
    dg.triangles.push([0, 1, 8]);
    assert_eq!(
        dg.check_closed(),
        Err(MeshError::Degenerate {
            count: 2,
            first: 12
        })
    );
    assert_eq!(dg.drop_degenerate(), 2);
    assert!(dg.check_closed().is_ok());
}

// ------------------------------------------------------------------------------------------
// Voxelisation
// ------------------------------------------------------------------------------------------

#[test]
fn cube_on_voxel_centres_is_exact() {
    // Faces through voxel centres exercise the tie-breaking on edges and vertices.
    let g = grid([20, 20, 20], [0.0; 3]);
    let m = box_mesh([2e-3; 3], [12e-3; 3]);
    let mask = voxelise(&m, &g).unwrap();
    assert_eq!(count(&mask), 1000);
    // x: 2 < i ≤ 12; y, z (perturbed +ε): 2 ≤ j < 12.
    assert!(mask.at(3, 2, 2) && mask.at(12, 11, 11));
    assert!(!mask.at(2, 5, 5) && !mask.at(13, 5, 5) && !mask.at(5, 12, 5) && !mask.at(5, 5, 1));
    // Off-lattice cube of 10.0 mm: also exactly 10 centres per axis.
    let m = box_mesh([2.3e-3, 2.7e-3, 1.1e-3], [12.3e-3, 12.7e-3, 11.1e-3]);
    assert_eq!(count(&voxelise(&m, &g).unwrap()), 1000);
    // A cube partly outside the grid is clipped.
    let m = box_mesh([-5e-3; 3], [4.5e-3; 3]);
    assert_eq!(count(&voxelise(&m, &g).unwrap()), 125);
    // Entirely outside: empty.
    let m = box_mesh([0.1; 3], [0.2; 3]);
    assert_eq!(count(&voxelise(&m, &g).unwrap()), 0);
}

#[test]
fn octahedron_with_vertices_and_edges_on_voxel_rows() {
    // |x − 10| + |y − 10| + |z − 10| ≤ 5 (voxel units): all six vertices are voxel centres and
    // many rows run exactly along edges and through vertices. Lattice points on the
    // surface are resolved as the point (i − δ, j + ε, k + ε²), δ ≫ ε ≫ ε² > 0.
    let c = 10.0;
    let r = 5.0;
    let v = [
        [c + r, c, c],
        [c - r, c, c],
        [c, c + r, c],
        [c, c - r, c],
        [c, c, c + r],
        [c, c, c - r],
    ];
    let mut triangles = Vec::new();
    for (sx, sy, sz) in [
        (0, 2, 4),
        (2, 1, 4),
        (1, 3, 4),
        (3, 0, 4),
        (2, 0, 5),
        (1, 2, 5),
        (3, 1, 5),
        (0, 3, 5),
    ] {
        triangles.push([sx, sy, sz]);
    }
    let m = TriMesh {
        vertices: v.iter().map(|p| p.map(|x| x * 1e-3)).collect(),
        triangles,
    };
    assert!(m.check_closed().is_ok());
    assert!((m.signed_volume() - 4.0 / 3.0 * 125e-9).abs() < 1e-20);
    let g = grid([21, 21, 21], [0.0; 3]);
    let mask = voxelise(&m, &g).unwrap();
    let (d, e, e2) = (1e-3, 1e-6, 1e-9);
    for (idx, &inside) in mask.data().iter().enumerate() {
        let [i, j, k] = mask.coords(idx);
        let f = (i as f64 - d - c).abs() + (j as f64 + e - c).abs() + (k as f64 + e2 - c).abs();
        assert_eq!(inside, f < r, "({i},{j},{k})");
    }
    // Strictly interior points 4/3·r³ + O(r²): here 231 lattice points have |·|₁ ≤ 5 and
    // 129 have |·|₁ < 5; the tie rule takes some of the 102 surface points.
    let n = count(&mask);
    assert!(n > 129 && n < 231, "{n}");
}

#[test]
fn sphere_volume_and_agreement_with_winding_number() {
    // Radius 20 mm, 5120 triangles, centre off the lattice.
    let c = [30.37e-3, 31.21e-3, 29.13e-3];
    let m = icosphere(4, 20e-3, c);
    let g = grid([60, 60, 60], [0.0; 3]);
    let mask = voxelise(&m, &g).unwrap();
    let v_mesh = m.signed_volume();
    let v_vox = count(&mask) as f64 * 1e-9;
    let v_ball = 4.0 / 3.0 * std::f64::consts::PI * 0.02f64.powi(3);
    // The polyhedron is slightly smaller than the ball.
    assert!(v_mesh < v_ball && v_mesh > 0.99 * v_ball);
    // Voxel-layer tolerance: well under half a voxel layer over the surface (A·h/2).
    let layer = 4.0 * std::f64::consts::PI * 0.02f64.powi(2) * 1e-3;
    println!(
        "sphere r=20 mm: voxels {} mm³, polyhedron {:.1} mm³, ball {:.1} mm³, layer {:.0} mm³",
        count(&mask),
        v_mesh * 1e9,
        v_ball * 1e9,
        layer * 1e9
    );
    assert!((v_vox - v_mesh).abs() < 0.05 * layer, "{v_vox} vs {v_mesh}");
    // Every voxel centre's status matches its distance from the centre (away from the
    // surface band between the inscribed and circumscribed radii).
    let r_in = 20e-3 * 0.995;
    for (idx, &inside) in mask.data().iter().enumerate() {
        let [i, j, k] = mask.coords(idx);
        let p = g.voxel_to_world([i as f64, j as f64, k as f64]);
        let d = ((p[0] - c[0]).powi(2) + (p[1] - c[1]).powi(2) + (p[2] - c[2]).powi(2)).sqrt();
        if d < r_in {
            assert!(inside, "({i},{j},{k}) at {d}");
        } else if d > 20e-3 {
            assert!(!inside, "({i},{j},{k}) at {d}");
        }
    }
    // Smaller sphere: exact agreement with the winding-number method.
    let m = icosphere(3, 10e-3, [15.41e-3, 14.77e-3, 15.23e-3]);
    let g = grid([32, 32, 32], [0.0; 3]);
    let a = voxelise(&m, &g).unwrap();
    let b = voxelise_with(&m, &g, VoxeliseMethod::WindingNumber).unwrap();
    assert_eq!(a, b);
    assert!(count(&a) > 4000);
}

#[test]
fn winding_number_handles_an_open_mesh() {
    // A cube with one face triangle missing: ray parity refuses, the winding number still
    // finds the interior away from the hole.
    let mut m = box_mesh([2.5e-3; 3], [9.5e-3; 3]);
    m.triangles.remove(2); // half of the z = hi face
    let g = grid([12, 12, 12], [0.0; 3]);
    assert!(voxelise(&m, &g).is_err());
    let w = voxelise_with(&m, &g, VoxeliseMethod::WindingNumber).unwrap();
    assert!(w.at(6, 6, 6) && w.at(3, 8, 8) && !w.at(1, 6, 6));
    assert_eq!(count(&w), 343);
    // Half a voxel under the hole the winding number drops towards ½.
    let under = m.winding_number([8e-3, 3e-3, 9e-3]);
    assert!(under > 0.5 && under < 0.75, "{under}");
    assert!((m.winding_number([6e-3; 3]) - 1.0).abs() > 0.05);
    let closed = box_mesh([2.5e-3; 3], [9.5e-3; 3]);
    assert_eq!(count(&voxelise(&closed, &g).unwrap()), 343);
    assert_eq!(
        voxelise_with(&closed, &g, VoxeliseMethod::WindingNumber).unwrap(),
        voxelise(&closed, &g).unwrap()
    );
}

/// Whether world point `p` is inside the placed unit cube (with a margin band excluded).
fn in_placed_cube(t: &Transform, p: [f64; 3]) -> Option<bool> {
    let u = t.units.to_metres();
    let q = t.rotation.transpose()
        * Vector3::new(
            p[0] - t.translation[0],
            p[1] - t.translation[1],
            p[2] - t.translation[2],
        );
    let local = [
        q[0] / (u * t.scale[0]),
        q[1] / (u * t.scale[1]),
        q[2] / (u * t.scale[2]),
    ];
    let margin = 1e-6;
    if local.iter().all(|&x| x > margin && x < 1.0 - margin) {
        Some(true)
    } else if local.iter().any(|&x| x < -margin || x > 1.0 + margin) {
        Some(false)
    } else {
        None
    }
}

#[test]
fn transformed_cube_matches_point_test_on_axis_and_oblique_grids() {
    // A unit cube in centimetres, scaled (2, 1, 1.5), rotated 30° about (1, 1, 1),
    // translated by (30, 32, 28) mm.
    let unit = box_mesh([0.0; 3], [1.0; 3]);
    let t = Transform::identity(StlUnits::Centimetre)
        .with_scale([2.0, 1.0, 1.5])
        .with_axis_angle_deg([1.0, 1.0, 1.0], 30.0)
        .with_translation([0.030, 0.032, 0.028]);
    let placed = unit.transformed(&t).unwrap();
    assert!((placed.signed_volume() - 3e-6).abs() < 1e-15);
    let oblique = {
        let r = Rotation3::from_axis_angle(&Unit::new_normalize(Vector3::new(0.2, -1.0, 0.4)), 0.7);
        let mut a = Matrix4::identity();
        a.fixed_view_mut::<3, 3>(0, 0).copy_from(
            &(r.matrix() * Matrix3::from_diagonal(&Vector3::new(0.9e-3, 1.1e-3, 0.8e-3))),
        );
        // Put the grid centre (voxel 45, 45, 45) on the cube centre.
        let centre = t.apply([0.5; 3]);
        let m = a.fixed_view::<3, 3>(0, 0) * Vector3::new(45.0, 45.0, 45.0);
        for d in 0..3 {
            a[(d, 3)] = centre[d] - m[d];
        }
        a
    };
    let grids = [
        grid([64, 64, 64], [0.0; 3]),
        LabelVolume::new([90, 90, 90], oblique, 0).unwrap(),
    ];
    for g in &grids {
        let mask = voxelise(&placed, g).unwrap();
        let mut checked = 0;
        for (idx, &inside) in mask.data().iter().enumerate() {
            let [i, j, k] = mask.coords(idx);
            if let Some(want) = in_placed_cube(&t, g.voxel_to_world([i as f64, j as f64, k as f64]))
            {
                assert_eq!(inside, want, "voxel ({i},{j},{k})");
                checked += want as usize;
            }
        }
        let v = count(&mask) as f64 * g.voxel_volume();
        assert!(checked > 1000);
        assert!((v - 3e-6).abs() < 0.1 * 3e-6, "volume {v}");
    }
    // Euler angles about z equal the axis-angle form.
    let e = Transform::default().with_euler_xyz_deg([0.0, 0.0, 30.0]);
    let a = Transform::default().with_axis_angle_deg([0.0, 0.0, 2.0], 30.0);
    assert!((e.rotation - a.rotation).abs().max() < 1e-15);
    // x then y: R_x(90) maps +y to +z, then R_y(90) maps +z to +x.
    let e = Transform::default().with_euler_xyz_deg([90.0, 90.0, 0.0]);
    let p = e.apply([0.0, 1.0, 0.0]);
    assert!(
        (p[0] - 1.0).abs() < 1e-15 && p[1].abs() < 1e-15 && p[2].abs() < 1e-15,
        "{p:?}"
    );
}

#[test]
fn transform_validation() {
    let m = box_mesh([0.0; 3], [1.0; 3]);
    let bad = [
        Transform::default().with_uniform_scale(0.0),
        Transform::default().with_scale([1.0, f64::NAN, 1.0]),
        Transform::default().with_translation([0.0, f64::INFINITY, 0.0]),
        Transform::default().with_axis_angle_deg([0.0; 3], 10.0),
        Transform::default().with_rotation_matrix(Matrix3::from_diagonal_element(2.0)),
        Transform::default()
            .with_rotation_matrix(Matrix3::from_diagonal(&Vector3::new(1.0, 1.0, -1.0))),
    ];
    for t in bad {
        assert!(
            matches!(m.transformed(&t), Err(ImageError::InvalidArgument { .. })),
            "{t:?}"
        );
    }
    let t = Transform::identity(StlUnits::Millimetre).with_translation([1.0, 0.0, 0.0]);
    let p = t.apply([1.0, 2.0, 3.0]);
    let want = [1.001, 0.002, 0.003];
    assert!((0..3).all(|d| (p[d] - want[d]).abs() < 1e-15), "{p:?}");
}

#[test]
fn paint_mesh_respects_overwrite_rules() {
    let base = {
        let mut g = grid([20, 20, 20], [0.0; 3]);
        // Label 5 in the half-space i < 8; label 3 in one voxel row.
        for k in 0..20 {
            for j in 0..20 {
                for i in 0..8 {
                    g.set(i, j, k, 5);
                }
            }
        }
        for i in 8..20 {
            g.set(i, 6, 6, 3);
        }
        g
    };
    // 10 mm cube in mm: voxels i ∈ 3..=12, j, k ∈ 2..=11 (as in cube_on_voxel_centres).
    let cube = box_mesh([2.0; 3], [12.0; 3]);
    let t = Transform::identity(StlUnits::Millimetre);
    let run = |rule: OverwriteRule| {
        let mut g = base.clone();
        let n = paint_mesh(&mut g, &cube, &t, 7, &rule).unwrap();
        (n, g)
    };
    let (n, g) = run(OverwriteRule::All);
    assert_eq!(n, 1000);
    assert_eq!(g.count(7), 1000);
    // Background only: cube voxels with i ≥ 8 (5 columns) minus the label-3 row (5 voxels).
    let (n, g) = run(OverwriteRule::BackgroundOnly);
    assert_eq!(n, 500 - 5);
    assert_eq!(g.count(5), base.count(5));
    let (n, _) = run(OverwriteRule::Only(vec![5]));
    assert_eq!(n, 500);
    let (n, g) = run(OverwriteRule::AllExcept(vec![5]));
    assert_eq!(n, 500);
    assert_eq!(g.count(3), base.count(3) - 5);
    let (n, _) = run(OverwriteRule::Only(vec![3, 0]));
    assert_eq!(n, 500);
    // An open mesh is an error and leaves the labels alone.
    let mut open = cube.clone();
    open.triangles.pop();
    let mut g = base.clone();
    assert!(paint_mesh(&mut g, &open, &t, 7, &OverwriteRule::All).is_err());
    assert_eq!(g, base);
}

#[test]
fn stl_file_to_labels_end_to_end() {
    // Export a sphere in mm to binary STL, read back, paint into a grid.
    let dir = tempfile::tempdir().unwrap();
    let m = icosphere(3, 6.0, [0.0; 3]);
    let p = dir.path().join("s.stl");
    write_stl_binary(&p, &m).unwrap();
    let r = read_stl(&p).unwrap();
    assert!(r.check_closed().is_ok());
    let mut g = grid([20, 20, 20], [0.0; 3]);
    let t = Transform::identity(StlUnits::Millimetre).with_translation([0.0101, 0.0099, 0.0102]);
    let n = paint_mesh(&mut g, &r, &t, 9, &OverwriteRule::BackgroundOnly).unwrap();
    let v = r.signed_volume(); // mm³
    assert!((n as f64 - v).abs() < 0.08 * v, "{n} vs {v}");
}

#[test]
fn performance_20k_triangles_in_head_sized_grid() {
    // 20 480-triangle icosphere of radius 90 mm in a 200 × 230 × 200 1 mm grid.
    let m = icosphere(5, 0.090, [0.1003, 0.1151, 0.0997]);
    assert_eq!(m.triangles.len(), 20480);
    let g = grid([200, 230, 200], [0.0; 3]);
    let t0 = Instant::now();
    let mask = voxelise(&m, &g).unwrap();
    let dt = t0.elapsed();
    let v = count(&mask) as f64 * 1e-9;
    println!(
        "voxelise: {} triangles into {:?} ({} voxels) in {:.3} s; {} inside ({:.4} vs {:.4} L)",
        m.triangles.len(),
        g.dims(),
        g.len(),
        dt.as_secs_f64(),
        count(&mask),
        v * 1e3,
        m.signed_volume() * 1e3
    );
    assert!((v - m.signed_volume()).abs() < 1e-3 * m.signed_volume());

    // NIfTI round trip of the painted head-sized label volume (timing print only).
    let mut labels = g.clone();
    let t0 = Instant::now();
    let n = paint_mesh(
        &mut labels,
        &m,
        &Transform::default(),
        4,
        &OverwriteRule::All,
    )
    .unwrap();
    let t_paint = t0.elapsed().as_secs_f64();
    assert_eq!(n, count(&mask));
    let dir = tempfile::tempdir().unwrap();
    for name in ["head.nii", "head.nii.gz"] {
        let p = dir.path().join(name);
        let t0 = Instant::now();
        write_labels(&p, &labels).unwrap();
        let tw = t0.elapsed().as_secs_f64();
        let t0 = Instant::now();
        let back = read_labels(&p).unwrap();
        let tr = t0.elapsed().as_secs_f64();
        assert_eq!(back, labels);
        println!("{name}: write {tw:.3} s, read {tr:.3} s (paint_mesh {t_paint:.3} s)");
    }
}
