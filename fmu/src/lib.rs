//! The FMU packager of HeadModel: a minimal ZIP writer (deflate via flate2, CRC-32 via
//! `flate2::Crc`; no zip crate needed for writing a handful of files) and the FMU layout.
//!
//! Layout of `HeadModel.fmu` (FMI 2.0 §2.4): `modelDescription.xml`,
//! `binaries/linux64/HeadModel.so`, `resources/` (default head labels and compartments,
//! `structures.json`, `materials.json`), `documentation/index.html`.
//!
//! ZIP format (APPNOTE 6.3): per entry a local file header (signature 0x04034b50, version
//! 20, method 8 = deflate, DOS time, CRC-32, sizes, name), the compressed data; then the
//! central directory (0x02014b50 per entry, with the local header offset) and the end of
//! central directory record (0x06054b50). No ZIP64: every size must fit 32 bits.
#![forbid(unsafe_code)]
#![warn(missing_docs)]

use std::io::Write;
use std::path::{Path, PathBuf};

use flate2::write::DeflateEncoder;
use flate2::{Compression, Crc};

/// CRC-32 (IEEE 802.3, as in ZIP) of `data`.
pub fn crc32(data: &[u8]) -> u32 {
    let mut c = Crc::new();
    c.update(data);
    c.sum()
}

/// A ZIP archive of `entries` (name, bytes), deflated, in the given order. Errors if a
/// name is empty, absolute or has a backslash, or an entry exceeds 4 GiB.
pub fn zip(entries: &[(String, Vec<u8>)]) -> std::io::Result<Vec<u8>> {
    let invalid = |m: String| std::io::Error::new(std::io::ErrorKind::InvalidInput, m);
    let mut out = Vec::new();
    let mut central = Vec::new();
    // 1980-01-01 00:00 in DOS format (reproducible archives).
    let (time, date): (u16, u16) = (0, (1 << 5) | 1);
    for (name, data) in entries {
        if name.is_empty() || name.starts_with('/') || name.contains('\\') {
            return Err(invalid(format!("bad ZIP entry name {name:?}")));
        }
        let mut enc = DeflateEncoder::new(Vec::new(), Compression::best());
        enc.write_all(data)?;
        let comp = enc.finish()?;
        let fit = |n: usize| {
            u32::try_from(n).map_err(|_| invalid(format!("{name}: {n} bytes need ZIP64")))
        };
        let (csize, usize_, offset) = (fit(comp.len())?, fit(data.len())?, fit(out.len())?);
        let crc = crc32(data);
        let n = name.len() as u16;
        let head = |sig: u32, central_dir: bool, buf: &mut Vec<u8>| {
            buf.extend_from_slice(&sig.to_le_bytes());
            if central_dir {
                buf.extend_from_slice(&20u16.to_le_bytes()); // version made by
            }
            buf.extend_from_slice(&20u16.to_le_bytes()); // version needed
            buf.extend_from_slice(&(1u16 << 11).to_le_bytes()); // flags: UTF-8 names
            buf.extend_from_slice(&8u16.to_le_bytes()); // deflate
            buf.extend_from_slice(&time.to_le_bytes());
            buf.extend_from_slice(&date.to_le_bytes());
            buf.extend_from_slice(&crc.to_le_bytes());
            buf.extend_from_slice(&csize.to_le_bytes());
            buf.extend_from_slice(&usize_.to_le_bytes());
            buf.extend_from_slice(&n.to_le_bytes());
            buf.extend_from_slice(&0u16.to_le_bytes()); // extra length
            if central_dir {
                buf.extend_from_slice(&0u16.to_le_bytes()); // comment length
                buf.extend_from_slice(&0u16.to_le_bytes()); // disk number
                buf.extend_from_slice(&0u16.to_le_bytes()); // internal attributes
                buf.extend_from_slice(&0u32.to_le_bytes()); // external attributes
                buf.extend_from_slice(&offset.to_le_bytes());
            }
            buf.extend_from_slice(name.as_bytes());
        };
        head(0x0403_4b50, false, &mut out);
        out.extend_from_slice(&comp);
        head(0x0201_4b50, true, &mut central);
    }
    let count = u16::try_from(entries.len()).map_err(|_| invalid("too many entries".into()))?;
    let cd_offset = u32::try_from(out.len()).map_err(|_| invalid("archive needs ZIP64".into()))?;
    let cd_size = central.len() as u32;
    out.extend_from_slice(&central);
    out.extend_from_slice(&0x0605_4b50u32.to_le_bytes());
    out.extend_from_slice(&0u16.to_le_bytes());
    out.extend_from_slice(&0u16.to_le_bytes());
    out.extend_from_slice(&count.to_le_bytes());
    out.extend_from_slice(&count.to_le_bytes());
    out.extend_from_slice(&cd_size.to_le_bytes());
    out.extend_from_slice(&cd_offset.to_le_bytes());
    out.extend_from_slice(&0u16.to_le_bytes());
    Ok(out)
}

/// Reads a ZIP archive written by [`zip`] (or any archive of stored or deflated entries
/// without ZIP64): the entries (name, bytes) in central-directory order, CRCs checked.
pub fn unzip(z: &[u8]) -> std::io::Result<Vec<(String, Vec<u8>)>> {
    let bad = |m: &str| std::io::Error::new(std::io::ErrorKind::InvalidData, m.to_string());
    let u16_at = |i: usize| -> std::io::Result<u16> {
        z.get(i..i + 2)
            .map(|b| u16::from_le_bytes([b[0], b[1]]))
            .ok_or_else(|| bad("truncated archive"))
    };
    let u32_at = |i: usize| -> std::io::Result<u32> {
        z.get(i..i + 4)
            .map(|b| u32::from_le_bytes([b[0], b[1], b[2], b[3]]))
            .ok_or_else(|| bad("truncated archive"))
    };
    let eocd = (0..z.len().saturating_sub(21))
        .rev()
        .find(|&i| z[i..].starts_with(&0x0605_4b50u32.to_le_bytes()))
        .ok_or_else(|| bad("no end of central directory record"))?;
    let count = u16_at(eocd + 10)? as usize;
    let mut at = u32_at(eocd + 16)? as usize;
    let mut out = Vec::with_capacity(count);
    for _ in 0..count {
        if u32_at(at)? != 0x0201_4b50 {
            return Err(bad("bad central directory entry"));
        }
        let method = u16_at(at + 10)?;
        let crc = u32_at(at + 16)?;
        let csize = u32_at(at + 20)? as usize;
        let n = u16_at(at + 28)? as usize;
        let extra = u16_at(at + 30)? as usize;
        let comment = u16_at(at + 32)? as usize;
        let local = u32_at(at + 42)? as usize;
        let name = String::from_utf8(
            z.get(at + 46..at + 46 + n)
                .ok_or_else(|| bad("truncated name"))?
                .to_vec(),
        )
        .map_err(|_| bad("entry name is not UTF-8"))?;
        at += 46 + n + extra + comment;
        let ln = u16_at(local + 26)? as usize;
        let le = u16_at(local + 28)? as usize;
        let start = local + 30 + ln + le;
        let data = z
            .get(start..start + csize)
            .ok_or_else(|| bad("truncated entry data"))?;
        let bytes = match method {
            0 => data.to_vec(),
            8 => {
                let mut v = Vec::new();
                std::io::Read::read_to_end(&mut flate2::read::DeflateDecoder::new(data), &mut v)?;
                v
            }
            m => {
                return Err(bad(&format!(
                    "{name}: compression method {m} not supported"
                )))
            }
        };
        if crc32(&bytes) != crc {
            return Err(bad(&format!("{name}: CRC mismatch")));
        }
        out.push((name, bytes));
    }
    Ok(out)
}

/// Unpacks the archive `z` into `dir` (entry names must be relative, without `..`).
pub fn unzip_to(z: &[u8], dir: &Path) -> std::io::Result<()> {
    for (name, bytes) in unzip(z)? {
        if name.starts_with('/') || name.split('/').any(|c| c == "..") {
            return Err(std::io::Error::new(
                std::io::ErrorKind::InvalidData,
                format!("unsafe entry name {name}"),
            ));
        }
        let p = dir.join(&name);
        if let Some(parent) = p.parent() {
            std::fs::create_dir_all(parent)?;
        }
        std::fs::write(p, bytes)?;
    }
    Ok(())
}

/// The files of the FMU, from the repository `root` and the shared library `so`.
pub fn fmu_entries(root: &Path, so: &Path) -> std::io::Result<Vec<(String, Vec<u8>)>> {
    let read = |p: PathBuf| {
        std::fs::read(&p)
            .map_err(|e| std::io::Error::new(e.kind(), format!("{}: {e}", p.display())))
    };
    let mut entries = vec![
        (
            "modelDescription.xml".to_string(),
            headmodel_modeldescription::model_description().into_bytes(),
        ),
        (
            "binaries/linux64/HeadModel.so".to_string(),
            read(so.to_path_buf())?,
        ),
    ];
    for f in [
        "default_head.nii.gz",
        "default_head_compartments.nii.gz",
        "structures.json",
        "materials.json",
    ] {
        entries.push((
            format!("resources/{f}"),
            read(root.join("resources").join(f))?,
        ));
    }
    entries.push((
        "documentation/index.html".to_string(),
        headmodel_modeldescription::documentation_html().into_bytes(),
    ));
    Ok(entries)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn crc_matches_the_check_value() {
        assert_eq!(crc32(b"123456789"), 0xcbf4_3926);
        assert_eq!(crc32(b""), 0);
    }

    #[test]
    fn archive_structure_and_round_trip_of_the_deflate_data() {
        let entries = vec![
            ("a.txt".to_string(), b"hello hello hello".to_vec()),
            ("d/b.bin".to_string(), (0..=255u8).collect()),
        ];
        let z = zip(&entries).unwrap();
        assert_eq!(&z[..4], &0x0403_4b50u32.to_le_bytes());
        let eocd = z.len() - 22;
        assert_eq!(&z[eocd..eocd + 4], &0x0605_4b50u32.to_le_bytes());
        assert_eq!(u16::from_le_bytes([z[eocd + 10], z[eocd + 11]]), 2);
        let cd = u32::from_le_bytes(z[eocd + 16..eocd + 20].try_into().unwrap()) as usize;
        assert_eq!(&z[cd..cd + 4], &0x0201_4b50u32.to_le_bytes());
        // First entry: inflate its data back.
        let csize = u32::from_le_bytes(z[18..22].try_into().unwrap()) as usize;
        let nlen = u16::from_le_bytes([z[26], z[27]]) as usize;
        assert_eq!(&z[30..30 + nlen], b"a.txt");
        let data = &z[30 + nlen..30 + nlen + csize];
        let mut back = Vec::new();
        std::io::Read::read_to_end(&mut flate2::read::DeflateDecoder::new(data), &mut back)
            .unwrap();
        assert_eq!(back, entries[0].1);
        assert_eq!(
            u32::from_le_bytes(z[14..18].try_into().unwrap()),
            crc32(&entries[0].1)
        );
        assert!(zip(&[("/abs".into(), vec![])]).is_err());
        assert_eq!(unzip(&z).unwrap(), entries);
        let mut broken = z.clone();
        broken[40] ^= 0xff;
        assert!(unzip(&broken).is_err());
        assert!(unzip(&z[..z.len() - 30]).is_err());
    }
}
