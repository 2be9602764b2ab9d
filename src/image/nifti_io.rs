//! NIfTI-1 reading and writing for [`Volume`] (`.nii`, and `.nii.gz` by extension).
//!
//! The 348-byte header is parsed by the `nifti` crate (which also detects byte-swapped,
//! big-endian files from `dim[0]`); the voxel data are decoded here from `vox_offset`,
//! `datatype` and the header's byte order, with our own size and range checks, so every
//! malformed file gives an [`ImageError::Nifti`] naming the file and the problem instead of
//! a panic.
//!
//! # Affine (voxel centre → world)
//!
//! Following the NIfTI-1 standard, in order of preference:
//!
//! 1. `sform_code > 0` ("method 3"): `x = srow_x · [i j k 1]ᵀ`, likewise y and z.
//! 2. `qform_code > 0` ("method 2"): `[x y z]ᵀ = R · diag(dx, dy, qfac·dz) · [i j k]ᵀ + q`,
//!    with `R` the rotation of the unit quaternion `(a, b, c, d)`, `a = √(1 − b² − c² − d²)`,
//!    `qfac = pixdim[0]` (−1 or +1; 0 is read as +1), `dx..dz = |pixdim[1..=3]|` and
//!    `q = (qoffset_x, qoffset_y, qoffset_z)`.
//! 3. Otherwise ("method 1"): `[x y z]ᵀ = diag(dx, dy, dz) · [i j k]ᵀ`.
//!
//! The result is converted once to metres using the spatial unit in `xyzt_units`
//! (metre, millimetre, micrometre; "unknown" (0) is taken as millimetre, as most tools do).
//!
//! # Writing
//!
//! Files are written little-endian, single-file (`n+1`), `vox_offset = 352`, with pixdim in
//! mm, `xyzt_units = 2` (mm), `scl_slope = 1`, `scl_inter = 0`, and both the sform (the
//! affine itself) and the qform (the nearest rotation·scaling, reflections carried by
//! `qfac = pixdim[0] = −1`) set. The codes are taken from [`NiftiWriteOptions`]; the default is
//! 2 ("aligned anatomical"), which claims only that the coordinates are in some anatomical
//! frame. To keep the codes of an input file, read them with [`read_meta`] and pass them on.
//! NIfTI stores the affine in `f32` millimetres, so a write → read round trip reproduces
//! the affine to `f32` precision (relative 6·10⁻⁸; exact for values representable in `f32` mm).
//!
//! Not supported (each a clear error): NIfTI-2, two-file `.hdr`/`.img` pairs, complex, RGB,
//! binary and float128 datatypes, and 4-D or higher images with more than one volume.
//! `bitpix` is not checked: `datatype` decides the element size.

use std::fs::File;
use std::io::{BufWriter, Read, Write};
use std::path::Path;

use flate2::read::MultiGzDecoder;
use flate2::write::GzEncoder;
use flate2::Compression;
use nalgebra::{Matrix3, Matrix4};
use nifti::{Endianness, NiftiHeader};

use super::volume::{GreyVolume, LabelVolume, LabelVolume16, Volume};
use super::ImageError;

/// Size of the NIfTI-1 header in bytes.
const HEADER_LEN: usize = 348;
/// Offset of the voxel data in the files we write (header + 4-byte extension flag).
const WRITE_VOX_OFFSET: usize = 352;

/// NIfTI `xform` codes of the sform and qform written by [`write_labels_with`] and friends.
///
/// Codes: 0 unknown, 1 scanner anatomical, 2 aligned anatomical, 3 Talairach, 4 MNI-152.
/// A code of 0 for either form means that form is written as "unset".
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub struct NiftiWriteOptions {
    /// `sform_code` (0..=4).
    pub sform_code: i16,
    /// `qform_code` (0..=4).
    pub qform_code: i16,
}

impl Default for NiftiWriteOptions {
    /// Both codes 2 ("aligned anatomical").
    fn default() -> Self {
        Self {
            sform_code: 2,
            qform_code: 2,
        }
    }
}

/// Which of the three NIfTI methods gave the affine of a file.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum AffineSource {
    /// `sform_code > 0`: the `srow_*` rows.
    Sform,
    /// `qform_code > 0`: quaternion, `pixdim` and `qfac`.
    Qform,
    /// Neither: `pixdim` scaling only, origin at voxel 0.
    Pixdim,
}

/// Header facts of a NIfTI file that [`Volume`] does not carry.
#[derive(Clone, Debug, PartialEq)]
pub struct NiftiMeta {
    /// Grid dimensions `[nx, ny, nz]`.
    pub dims: [usize; 3],
    /// The NIfTI `datatype` code (2 uint8, 4 int16, 16 float32, …).
    pub datatype: i16,
    /// `sform_code` as read.
    pub sform_code: i16,
    /// `qform_code` as read.
    pub qform_code: i16,
    /// Which method gave the affine.
    pub affine_source: AffineSource,
    /// Voxel-centre → world affine, metres.
    pub affine: Matrix4<f64>,
    /// Whether the file was big-endian (byte-swapped on this machine).
    pub big_endian: bool,
}

impl NiftiMeta {
    /// Write options that keep this file's sform and qform codes (codes of 0 become 2, since
    /// the writer always sets both forms).
    pub fn write_options(&self) -> NiftiWriteOptions {
        let keep = |c: i16| if (1..=4).contains(&c) { c } else { 2 };
        NiftiWriteOptions {
            sform_code: keep(self.sform_code),
            qform_code: keep(self.qform_code),
        }
    }
}

/// Read only the header of a NIfTI-1 file: dims, datatype, codes and affine (metres).
pub fn read_meta(path: impl AsRef<Path>) -> Result<NiftiMeta, ImageError> {
    let path = path.as_ref();
    let bytes = load(path, Some(HEADER_LEN))?;
    Ok(parse(path, &bytes)?.meta)
}

/// Read a label volume (one `u8` structure id per voxel).
///
/// Accepted: any integer datatype whose values all lie in `0..=255`, and float datatypes
/// whose values are all integral and in range (after `scl_slope`/`scl_inter` scaling when
/// `scl_slope` is finite and non-zero). Otherwise an [`ImageError::Nifti`] names the first
/// offending voxel, its value and the datatype.
pub fn read_labels(path: impl AsRef<Path>) -> Result<LabelVolume, ImageError> {
    read_integral(path.as_ref(), 255.0, |v| v as u8)
}

/// Read a label volume from the bytes of a `.nii` or `.nii.gz` file held in memory (e.g. an
/// embedded resource); `origin` names it in errors. Gzip is detected by its magic bytes.
pub fn read_labels_bytes(
    origin: impl AsRef<Path>,
    bytes: &[u8],
) -> Result<LabelVolume, ImageError> {
    let origin = origin.as_ref();
    if bytes.starts_with(&[0x1f, 0x8b]) {
        let mut raw = Vec::new();
        MultiGzDecoder::new(bytes)
            .read_to_end(&mut raw)
            .map_err(|e| nifti_err(origin, format!("corrupt gzip stream: {e}")))?;
        read_integral_bytes(origin, &raw, 255.0, |v| v as u8)
    } else {
        read_integral_bytes(origin, bytes, 255.0, |v| v as u8)
    }
}

/// Read a wide label volume (`u16` ids), accepting values in `0..=65535` under the same
/// rules as [`read_labels`].
pub fn read_labels_u16(path: impl AsRef<Path>) -> Result<LabelVolume16, ImageError> {
    read_integral(path.as_ref(), 65535.0, |v| v as u16)
}

/// Read a greyscale volume from any real numeric datatype, applying
/// `value = scl_slope · stored + scl_inter` when `scl_slope` is finite and non-zero.
///
/// Non-finite stored floats (NaN masks) are kept as they are.
pub fn read_grey(path: impl AsRef<Path>) -> Result<GreyVolume, ImageError> {
    let path = path.as_ref();
    let bytes = load(path, None)?;
    let parsed = parse(path, &bytes)?;
    check_data_len(path, &parsed, bytes.len())?;
    let n = voxel_count(&parsed.meta.dims);
    let mut out = Vec::with_capacity(n);
    let (slope, inter) = parsed.scaling;
    decode(&parsed, &bytes, |_, v| {
        let v = if slope != 0.0 { slope * v + inter } else { v };
        out.push(v as f32);
        Ok(())
    })?;
    finish(path, parsed.meta, out)
}

/// Write a label volume as NIfTI-1 uint8 (`intent_code` = 1002, "label"), gzip-compressed
/// if the file name ends in `.gz`; sform and qform codes 2 (see [`write_labels_with`]).
pub fn write_labels(path: impl AsRef<Path>, vol: &LabelVolume) -> Result<(), ImageError> {
    write_labels_with(path, vol, NiftiWriteOptions::default())
}

/// [`write_labels`] with explicit sform/qform codes.
pub fn write_labels_with(
    path: impl AsRef<Path>,
    vol: &LabelVolume,
    opts: NiftiWriteOptions,
) -> Result<(), ImageError> {
    write_volume(path.as_ref(), vol, opts, 2, 8, 1002, |w, d: &[u8]| {
        w.write_all(d)
    })
}

/// Write a wide label volume as NIfTI-1 uint16 (`intent_code` = 1002), codes as in
/// [`write_labels_with`].
pub fn write_labels_u16(
    path: impl AsRef<Path>,
    vol: &LabelVolume16,
    opts: NiftiWriteOptions,
) -> Result<(), ImageError> {
    write_volume(path.as_ref(), vol, opts, 512, 16, 1002, |w, d: &[u16]| {
        d.iter().try_for_each(|v| w.write_all(&v.to_le_bytes()))
    })
}

/// Write a greyscale volume as NIfTI-1 float32, gzip-compressed if the name ends in `.gz`;
/// sform and qform codes 2.
pub fn write_grey(path: impl AsRef<Path>, vol: &GreyVolume) -> Result<(), ImageError> {
    write_grey_with(path, vol, NiftiWriteOptions::default())
}

/// [`write_grey`] with explicit sform/qform codes.
pub fn write_grey_with(
    path: impl AsRef<Path>,
    vol: &GreyVolume,
    opts: NiftiWriteOptions,
) -> Result<(), ImageError> {
    write_volume(path.as_ref(), vol, opts, 16, 32, 0, |w, d: &[f32]| {
        d.iter().try_for_each(|v| w.write_all(&v.to_le_bytes()))
    })
}

// ---------------------------------------------------------------------------------------
// Reading
// ---------------------------------------------------------------------------------------

fn nifti_err(path: &Path, reason: impl Into<String>) -> ImageError {
    ImageError::Nifti {
        path: path.to_path_buf(),
        reason: reason.into(),
    }
}

fn io_err(path: &Path, source: std::io::Error) -> ImageError {
    ImageError::Io {
        path: path.to_path_buf(),
        source,
    }
}

fn is_gz_name(path: &Path) -> bool {
    path.extension()
        .and_then(|e| e.to_str())
        .is_some_and(|e| e.eq_ignore_ascii_case("gz"))
}

/// The (decompressed) bytes of the file, all of them or at most `limit`.
fn load(path: &Path, limit: Option<usize>) -> Result<Vec<u8>, ImageError> {
    let file = File::open(path).map_err(|e| io_err(path, e))?;
    let mut reader: Box<dyn Read> = Box::new(std::io::BufReader::new(file));
    let gz = is_gz_name(path);
    if gz {
        reader = Box::new(MultiGzDecoder::new(reader));
    }
    if let Some(l) = limit {
        reader = Box::new(reader.take(l as u64));
    }
    let mut bytes = Vec::new();
    match reader.read_to_end(&mut bytes) {
        Ok(_) => Ok(bytes),
        Err(e) if gz && e.kind() != std::io::ErrorKind::PermissionDenied => Err(nifti_err(
            path,
            format!("corrupt gzip stream (the name ends in .gz): {e}"),
        )),
        Err(e) => Err(io_err(path, e)),
    }
}

/// The supported datatypes, with their storage size in bytes.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Dtype {
    U8,
    I8,
    I16,
    U16,
    I32,
    U32,
    I64,
    U64,
    F32,
    F64,
}

impl Dtype {
    fn from_code(code: i16) -> Result<Self, String> {
        Ok(match code {
            2 => Self::U8,
            256 => Self::I8,
            4 => Self::I16,
            512 => Self::U16,
            8 => Self::I32,
            768 => Self::U32,
            1024 => Self::I64,
            1280 => Self::U64,
            16 => Self::F32,
            64 => Self::F64,
            other => {
                let name = match other {
                    0 => "unknown (0)",
                    1 => "binary (1 bit)",
                    32 => "complex64",
                    128 => "RGB24",
                    1536 => "float128",
                    1792 => "complex128",
                    2048 => "complex256",
                    2304 => "RGBA32",
                    _ => "not a NIfTI-1 datatype",
                };
                return Err(format!("unsupported datatype {other} ({name})"));
            }
        })
    }

    fn size(self) -> usize {
        match self {
            Self::U8 | Self::I8 => 1,
            Self::I16 | Self::U16 => 2,
            Self::I32 | Self::U32 | Self::F32 => 4,
            Self::I64 | Self::U64 | Self::F64 => 8,
        }
    }

    fn name(self) -> &'static str {
        match self {
            Self::U8 => "uint8",
            Self::I8 => "int8",
            Self::I16 => "int16",
            Self::U16 => "uint16",
            Self::I32 => "int32",
            Self::U32 => "uint32",
            Self::I64 => "int64",
            Self::U64 => "uint64",
            Self::F32 => "float32",
            Self::F64 => "float64",
        }
    }
}

struct Parsed {
    meta: NiftiMeta,
    dtype: Dtype,
    offset: usize,
    /// `(slope, inter)`; slope 0 means "no scaling".
    scaling: (f64, f64),
}

fn voxel_count(dims: &[usize; 3]) -> usize {
    dims[0] * dims[1] * dims[2]
}

/// Parse and check the header, and check the data are all there.
fn parse(path: &Path, bytes: &[u8]) -> Result<Parsed, ImageError> {
    if bytes.is_empty() {
        return Err(nifti_err(path, "file is empty"));
    }
    if bytes.len() >= 8 && &bytes[4..8] == b"n+2\0" {
        return Err(nifti_err(
            path,
            "NIfTI-2 (540-byte header) is not supported; save as NIfTI-1",
        ));
    }
    if bytes.starts_with(&[0x1f, 0x8b]) && !is_gz_name(path) {
        return Err(nifti_err(
            path,
            "the file is gzip-compressed but its name does not end in .gz",
        ));
    }
    if bytes.len() < HEADER_LEN {
        return Err(nifti_err(
            path,
            format!(
                "truncated header: {} bytes, a NIfTI-1 header has {HEADER_LEN}",
                bytes.len()
            ),
        ));
    }
    let magic = &bytes[344..348];
    if magic == b"ni1\0" {
        return Err(nifti_err(
            path,
            "two-file NIfTI (.hdr/.img, magic \"ni1\") is not supported; convert to a single .nii",
        ));
    }
    if magic != b"n+1\0" {
        return Err(nifti_err(
            path,
            format!("bad magic {magic:?} at byte 344 (expected \"n+1\\0\"): not a NIfTI-1 file"),
        ));
    }
    let h = NiftiHeader::from_reader(&bytes[..HEADER_LEN])
        .map_err(|e| nifti_err(path, format!("unreadable header: {e}")))?;
    if h.sizeof_hdr != HEADER_LEN as i32 {
        return Err(nifti_err(
            path,
            format!("sizeof_hdr is {} (expected 348)", h.sizeof_hdr),
        ));
    }
    let big_endian = h.endianness == Endianness::Big;

    // Dimensions: stored as signed 16-bit; the crate reads them unsigned.
    let dim: Vec<i64> = h.dim.iter().map(|&d| d as i16 as i64).collect();
    let ndim = dim[0];
    if !(3..=7).contains(&ndim) {
        return Err(nifti_err(
            path,
            format!("dim[0] = {ndim}: not a 3-D volume (need dim[0] = 3, or more with trailing dims of 1)"),
        ));
    }
    for (a, &d) in dim.iter().enumerate().take(ndim as usize + 1).skip(1) {
        if d <= 0 {
            return Err(nifti_err(path, format!("dim[{a}] = {d} is not positive")));
        }
        if a > 3 && d != 1 {
            return Err(nifti_err(
                path,
                format!("dim[{a}] = {d}: a {ndim}-D image with more than one 3-D volume is not supported"),
            ));
        }
    }
    let dims = [dim[1] as usize, dim[2] as usize, dim[3] as usize];

    let dtype = Dtype::from_code(h.datatype).map_err(|r| nifti_err(path, r))?;

    let vo = h.vox_offset;
    if !vo.is_finite() || vo < HEADER_LEN as f32 || vo.fract() != 0.0 {
        return Err(nifti_err(
            path,
            format!("vox_offset = {vo} is not an integer ≥ 348"),
        ));
    }
    let offset = vo as usize;

    // Spatial unit → metres.
    let unit = match h.xyzt_units & 0x07 {
        0 | 2 => 1e-3,
        1 => 1.0,
        3 => 1e-6,
        u => {
            return Err(nifti_err(
                path,
                format!("xyzt_units spatial code {u} is not a NIfTI length unit"),
            ))
        }
    };
    let (affine_mm, affine_source) = header_affine(path, &h)?;
    let mut affine = affine_mm;
    for r in 0..3 {
        for c in 0..4 {
            affine[(r, c)] *= unit;
        }
    }
    let det = affine.fixed_view::<3, 3>(0, 0).determinant();
    if !affine.iter().all(|v| v.is_finite()) || det.abs() < 1e-30 {
        return Err(nifti_err(
            path,
            format!("{affine_source:?} affine is singular or not finite (det = {det:e} m³)"),
        ));
    }

    let slope = h.scl_slope as f64;
    let inter = h.scl_inter as f64;
    let scaling = if slope.is_finite() && slope != 0.0 {
        (slope, if inter.is_finite() { inter } else { 0.0 })
    } else {
        (0.0, 0.0)
    };

    Ok(Parsed {
        meta: NiftiMeta {
            dims,
            datatype: h.datatype,
            sform_code: h.sform_code,
            qform_code: h.qform_code,
            affine_source,
            affine,
            big_endian,
        },
        dtype,
        offset,
        scaling,
    })
}

/// The header's affine in the file's own length unit, and which method gave it.
fn header_affine(path: &Path, h: &NiftiHeader) -> Result<(Matrix4<f64>, AffineSource), ImageError> {
    if h.sform_code > 0 {
        let mut a = Matrix4::identity();
        for (r, row) in [h.srow_x, h.srow_y, h.srow_z].iter().enumerate() {
            for c in 0..4 {
                a[(r, c)] = row[c] as f64;
            }
        }
        return Ok((a, AffineSource::Sform));
    }
    let mut d = [0.0f64; 3];
    for (a, da) in d.iter_mut().enumerate() {
        let p = h.pixdim[a + 1];
        if !p.is_finite() || p == 0.0 {
            return Err(nifti_err(
                path,
                format!(
                    "pixdim[{}] = {p} (zero or not finite) and no sform to fall back on",
                    a + 1
                ),
            ));
        }
        *da = (p as f64).abs();
    }
    if h.qform_code > 0 {
        let (b, c, dq) = (h.quatern_b as f64, h.quatern_c as f64, h.quatern_d as f64);
        if ![b, c, dq].iter().all(|v| v.is_finite())
            || ![h.quatern_x, h.quatern_y, h.quatern_z]
                .iter()
                .all(|v| v.is_finite())
        {
            return Err(nifti_err(path, "qform quaternion or offset is not finite"));
        }
        let qfac = if h.pixdim[0] < 0.0 { -1.0 } else { 1.0 };
        let r = quaternion_to_rotation(b, c, dq);
        let mut a = Matrix4::identity();
        let scale = [d[0], d[1], qfac * d[2]];
        for row in 0..3 {
            for col in 0..3 {
                a[(row, col)] = r[(row, col)] * scale[col];
            }
        }
        a[(0, 3)] = h.quatern_x as f64;
        a[(1, 3)] = h.quatern_y as f64;
        a[(2, 3)] = h.quatern_z as f64;
        return Ok((a, AffineSource::Qform));
    }
    let mut a = Matrix4::identity();
    for (i, &di) in d.iter().enumerate() {
        a[(i, i)] = di;
    }
    Ok((a, AffineSource::Pixdim))
}

/// The NIfTI rotation of the quaternion `(a, b, c, d)`, `a = √(1 − b² − c² − d²)`
/// (if `b² + c² + d² > 1` by rounding, `(b, c, d)` is normalised and `a = 0`).
fn quaternion_to_rotation(b: f64, c: f64, d: f64) -> Matrix3<f64> {
    let s = b * b + c * c + d * d;
    let (a, b, c, d) = if s > 1.0 {
        let n = s.sqrt();
        (0.0, b / n, c / n, d / n)
    } else {
        ((1.0 - s).sqrt(), b, c, d)
    };
    Matrix3::new(
        a * a + b * b - c * c - d * d,
        2.0 * (b * c - a * d),
        2.0 * (b * d + a * c),
        2.0 * (b * c + a * d),
        a * a + c * c - b * b - d * d,
        2.0 * (c * d - a * b),
        2.0 * (b * d - a * c),
        2.0 * (c * d + a * b),
        a * a + d * d - c * c - b * b,
    )
}

/// The quaternion `(b, c, d)` (with `a ≥ 0`) of a proper rotation matrix.
fn rotation_to_quaternion(r: &Matrix3<f64>) -> [f64; 3] {
    let (r11, r12, r13) = (r[(0, 0)], r[(0, 1)], r[(0, 2)]);
    let (r21, r22, r23) = (r[(1, 0)], r[(1, 1)], r[(1, 2)]);
    let (r31, r32, r33) = (r[(2, 0)], r[(2, 1)], r[(2, 2)]);
    let trace1 = r11 + r22 + r33 + 1.0;
    let (a, b, c, d);
    if trace1 > 0.5 {
        a = 0.5 * trace1.sqrt();
        b = 0.25 * (r32 - r23) / a;
        c = 0.25 * (r13 - r31) / a;
        d = 0.25 * (r21 - r12) / a;
    } else {
        let xd = 1.0 + r11 - (r22 + r33);
        let yd = 1.0 + r22 - (r11 + r33);
        let zd = 1.0 + r33 - (r11 + r22);
        if xd > 1.0 {
            b = 0.5 * xd.sqrt();
            c = 0.25 * (r12 + r21) / b;
            d = 0.25 * (r13 + r31) / b;
            a = 0.25 * (r32 - r23) / b;
        } else if yd > 1.0 {
            c = 0.5 * yd.sqrt();
            b = 0.25 * (r12 + r21) / c;
            d = 0.25 * (r23 + r32) / c;
            a = 0.25 * (r13 - r31) / c;
        } else {
            d = 0.5 * zd.sqrt();
            b = 0.25 * (r13 + r31) / d;
            c = 0.25 * (r23 + r32) / d;
            a = 0.25 * (r21 - r12) / d;
        }
    }
    if a < 0.0 {
        [-b, -c, -d]
    } else {
        [b, c, d]
    }
}

/// Decode every stored value (as f64, before scaling) into `sink(linear_index, value)`.
fn decode(
    parsed: &Parsed,
    bytes: &[u8],
    mut sink: impl FnMut(usize, f64) -> Result<(), ImageError>,
) -> Result<(), ImageError> {
    let n = voxel_count(&parsed.meta.dims);
    let size = parsed.dtype.size();
    let raw = &bytes[parsed.offset..parsed.offset + n * size];
    let big = parsed.meta.big_endian;
    macro_rules! run {
        ($t:ty, $n:expr) => {{
            for (idx, c) in raw.chunks_exact($n).enumerate() {
                let mut arr = [0u8; $n];
                arr.copy_from_slice(c);
                let v = if big {
                    <$t>::from_be_bytes(arr)
                } else {
                    <$t>::from_le_bytes(arr)
                };
                sink(idx, v as f64)?;
            }
        }};
    }
    match parsed.dtype {
        Dtype::U8 => run!(u8, 1),
        Dtype::I8 => run!(i8, 1),
        Dtype::I16 => run!(i16, 2),
        Dtype::U16 => run!(u16, 2),
        Dtype::I32 => run!(i32, 4),
        Dtype::U32 => run!(u32, 4),
        Dtype::I64 => run!(i64, 8),
        Dtype::U64 => run!(u64, 8),
        Dtype::F32 => run!(f32, 4),
        Dtype::F64 => run!(f64, 8),
    }
    Ok(())
}

/// Check the data are all present (after the header was parsed).
fn check_data_len(path: &Path, parsed: &Parsed, len: usize) -> Result<(), ImageError> {
    let n = voxel_count(&parsed.meta.dims);
    let need = n
        .checked_mul(parsed.dtype.size())
        .and_then(|b| b.checked_add(parsed.offset))
        .ok_or_else(|| nifti_err(path, "voxel data size overflows"))?;
    if len < need {
        return Err(nifti_err(
            path,
            format!(
                "truncated data: {} voxels of {} from offset {} need {need} bytes, the file has {len}",
                n,
                parsed.dtype.name(),
                parsed.offset
            ),
        ));
    }
    Ok(())
}

fn read_integral<T>(
    path: &Path,
    max: f64,
    cast: impl Fn(f64) -> T,
) -> Result<Volume<T>, ImageError> {
    let bytes = load(path, None)?;
    read_integral_bytes(path, &bytes, max, cast)
}

fn read_integral_bytes<T>(
    path: &Path,
    bytes: &[u8],
    max: f64,
    cast: impl Fn(f64) -> T,
) -> Result<Volume<T>, ImageError> {
    let parsed = parse(path, bytes)?;
    check_data_len(path, &parsed, bytes.len())?;
    let dims = parsed.meta.dims;
    let mut out = Vec::with_capacity(voxel_count(&dims));
    let (slope, inter) = parsed.scaling;
    let dname = parsed.dtype.name();
    decode(&parsed, bytes, |idx, v| {
        let v = if slope != 0.0 { slope * v + inter } else { v };
        if !(0.0..=max).contains(&v) || v.fract() != 0.0 {
            let (i, j, k) = (
                idx % dims[0],
                (idx / dims[0]) % dims[1],
                idx / (dims[0] * dims[1]),
            );
            return Err(nifti_err(
                path,
                format!(
                    "voxel ({i}, {j}, {k}) has value {v} ({dname}{}), not a label in 0..={max}",
                    if slope != 0.0 {
                        " after scl_slope/scl_inter"
                    } else {
                        ""
                    }
                ),
            ));
        }
        out.push(cast(v));
        Ok(())
    })?;
    finish(path, parsed.meta, out)
}

fn finish<T>(path: &Path, meta: NiftiMeta, data: Vec<T>) -> Result<Volume<T>, ImageError> {
    Volume::from_vec(meta.dims, meta.affine, data).map_err(|e| nifti_err(path, e.to_string()))
}

// ---------------------------------------------------------------------------------------
// Writing
// ---------------------------------------------------------------------------------------

/// The 352 bytes (header + empty extension flag) of a file we write, little-endian.
fn build_header<T>(
    path: &Path,
    vol: &Volume<T>,
    opts: NiftiWriteOptions,
    datatype: i16,
    bitpix: i16,
    intent: i16,
) -> Result<[u8; WRITE_VOX_OFFSET], ImageError> {
    for (name, c) in [
        ("sform_code", opts.sform_code),
        ("qform_code", opts.qform_code),
    ] {
        if !(0..=4).contains(&c) {
            return Err(ImageError::InvalidArgument {
                name: name.into(),
                reason: format!("{c} is not a NIfTI xform code (0..=4)"),
            });
        }
    }
    let dims = vol.dims();
    if let Some(&d) = dims.iter().find(|&&d| d > i16::MAX as usize) {
        return Err(nifti_err(
            path,
            format!("dimension {d} exceeds the NIfTI-1 limit of 32767"),
        ));
    }
    // Affine in millimetres.
    let mut a = *vol.affine();
    for r in 0..3 {
        for c in 0..4 {
            a[(r, c)] *= 1e3;
        }
    }
    // qform: M = R · diag(s) with s the column norms; a reflection goes into qfac.
    let m = a.fixed_view::<3, 3>(0, 0).into_owned();
    let s = [m.column(0).norm(), m.column(1).norm(), m.column(2).norm()];
    let mut r =
        Matrix3::from_columns(&[m.column(0) / s[0], m.column(1) / s[1], m.column(2) / s[2]]);
    let qfac = if r.determinant() < 0.0 {
        r.set_column(2, &(-r.column(2)));
        -1.0f32
    } else {
        1.0f32
    };
    // Nearest rotation (polar factor), in case the affine has shear.
    let svd = r.svd(true, true);
    if let (Some(u), Some(vt)) = (svd.u, svd.v_t) {
        let mut q = u * vt;
        if q.determinant() < 0.0 {
            // Cannot happen for det(r) > 0, kept as a guard against rounding.
            q = r;
        }
        r = q;
    }
    let quat = rotation_to_quaternion(&r);

    let mut h = [0u8; WRITE_VOX_OFFSET];
    let put_i16 =
        |h: &mut [u8], off: usize, v: i16| h[off..off + 2].copy_from_slice(&v.to_le_bytes());
    let put_i32 =
        |h: &mut [u8], off: usize, v: i32| h[off..off + 4].copy_from_slice(&v.to_le_bytes());
    let put_f32 =
        |h: &mut [u8], off: usize, v: f32| h[off..off + 4].copy_from_slice(&v.to_le_bytes());
    put_i32(&mut h, 0, HEADER_LEN as i32); // sizeof_hdr
    h[38] = b'r'; // regular
    let dim = [
        3,
        dims[0] as i16,
        dims[1] as i16,
        dims[2] as i16,
        1,
        1,
        1,
        1,
    ];
    for (n, &d) in dim.iter().enumerate() {
        put_i16(&mut h, 40 + 2 * n, d);
    }
    put_i16(&mut h, 68, intent);
    put_i16(&mut h, 70, datatype);
    put_i16(&mut h, 72, bitpix);
    let pixdim = [
        qfac,
        s[0] as f32,
        s[1] as f32,
        s[2] as f32,
        1.0,
        1.0,
        1.0,
        1.0,
    ];
    for (n, &p) in pixdim.iter().enumerate() {
        put_f32(&mut h, 76 + 4 * n, p);
    }
    put_f32(&mut h, 108, WRITE_VOX_OFFSET as f32);
    put_f32(&mut h, 112, 1.0); // scl_slope
    put_f32(&mut h, 116, 0.0); // scl_inter
    h[123] = 2; // xyzt_units: mm, no time unit
    let descrip = b"HeadModel";
    h[148..148 + descrip.len()].copy_from_slice(descrip);
    put_i16(&mut h, 252, opts.qform_code);
    put_i16(&mut h, 254, opts.sform_code);
    for (n, &q) in quat.iter().enumerate() {
        put_f32(&mut h, 256 + 4 * n, q as f32);
    }
    for n in 0..3 {
        put_f32(&mut h, 268 + 4 * n, a[(n, 3)] as f32);
    }
    for row in 0..3 {
        for c in 0..4 {
            put_f32(&mut h, 280 + 16 * row + 4 * c, a[(row, c)] as f32);
        }
    }
    h[344..348].copy_from_slice(b"n+1\0");
    Ok(h)
}

fn write_volume<T>(
    path: &Path,
    vol: &Volume<T>,
    opts: NiftiWriteOptions,
    datatype: i16,
    bitpix: i16,
    intent: i16,
    body: impl Fn(&mut dyn Write, &[T]) -> std::io::Result<()>,
) -> Result<(), ImageError> {
    let header = build_header(path, vol, opts, datatype, bitpix, intent)?;
    let file = File::create(path).map_err(|e| io_err(path, e))?;
    let buf = BufWriter::new(file);
    let result = if is_gz_name(path) {
        let mut gz = GzEncoder::new(buf, Compression::new(4));
        gz.write_all(&header)
            .and_then(|_| body(&mut gz, vol.data()))
            .and_then(|_| gz.finish())
            .and_then(|mut b| b.flush())
    } else {
        let mut w = buf;
        w.write_all(&header)
            .and_then(|_| body(&mut w, vol.data()))
            .and_then(|_| w.flush())
    };
    result.map_err(|e| io_err(path, e))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn rot(axis: [f64; 3], deg: f64) -> Matrix3<f64> {
        let ax = nalgebra::Unit::new_normalize(nalgebra::Vector3::from(axis));
        *nalgebra::Rotation3::from_axis_angle(&ax, deg.to_radians()).matrix()
    }

    #[test]
    fn quaternion_round_trip_all_branches() {
        // Identity, small, 90°, 180° about each axis (the a ≈ 0 branches), generic.
        let cases = [
            rot([1.0, 0.0, 0.0], 0.0),
            rot([1.0, 2.0, 3.0], 17.0),
            rot([0.0, 0.0, 1.0], 90.0),
            rot([1.0, 0.0, 0.0], 180.0),
            rot([0.0, 1.0, 0.0], 180.0),
            rot([0.0, 0.0, 1.0], 180.0),
            rot([1.0, 1.0, 0.0], 179.0),
            rot([-0.3, 0.5, 0.8], 250.0),
        ];
        for r in cases {
            let [b, c, d] = rotation_to_quaternion(&r);
            let back = quaternion_to_rotation(b, c, d);
            assert!((back - r).abs().max() < 1e-12, "{r} vs {back}");
        }
    }

    #[test]
    fn quaternion_of_90_about_z_is_hand_value() {
        // 90° about z: q = (cos 45°, 0, 0, sin 45°).
        let [b, c, d] = rotation_to_quaternion(&rot([0.0, 0.0, 1.0], 90.0));
        let h = std::f64::consts::FRAC_1_SQRT_2;
        assert!(b.abs() < 1e-15 && c.abs() < 1e-15 && (d - h).abs() < 1e-15);
        let r = quaternion_to_rotation(0.0, 0.0, h);
        // x axis goes to +y.
        assert!((r[(1, 0)] - 1.0).abs() < 1e-15 && r[(0, 0)].abs() < 1e-15);
    }

    #[test]
    fn dtype_sizes_and_rejections() {
        assert_eq!(Dtype::from_code(4).unwrap().size(), 2);
        assert_eq!(Dtype::from_code(64).unwrap().size(), 8);
        assert!(Dtype::from_code(32).unwrap_err().contains("complex64"));
        assert!(Dtype::from_code(128).unwrap_err().contains("RGB24"));
    }
}
