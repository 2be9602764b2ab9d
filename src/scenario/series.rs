//! VTU time series with a ParaView `.pvd` index.
//!
//! Each frame is one `.vtu` (VTK XML unstructured grid, inline binary arrays as in
//! [`crate::mesh::vtu`]) of the solver mesh in its **deformed** configuration: points are
//! the reference coordinates plus the displacement (m), with point data `displacement` and
//! `velocity` on every node (the mid-edge nodes of quadratic tetrahedra included), and the
//! caller's cell data (one value per solid element in the solver's global order:
//! hexahedra, VTK type 12, then tetrahedra, type 10, then quadratic tetrahedra, type 24
//! `VTK_QUADRATIC_TETRA`, whose 10 nodes are the solver's: the corners, then the mid-edge
//! nodes in [`crate::mesh::TET10_EDGES`] order, which is VTK's). The `.pvd` collection lists every frame
//! with its time and is rewritten after each frame, so a run that stops early leaves a valid
//! series of the frames written so far.

use std::io::Write;
use std::path::{Path, PathBuf};

use super::ScenarioError;
use crate::mesh::vtu::{array, f64s, i64s};
use crate::solver::Mesh;

/// A cell-data array of a frame.
pub enum CellField<'a> {
    /// Float64 scalars, one per solid element (solver order: hex8, tet4, tet10).
    F64(&'a str, &'a [f64]),
    /// UInt8 scalars (ids, flags), one per solid element.
    U8(&'a str, &'a [u8]),
}

/// A `.pvd` series being written: `<dir>/<stem>.pvd` and `<dir>/<stem>_NNNN.vtu`.
#[derive(Debug)]
pub struct VtuSeries {
    dir: PathBuf,
    stem: String,
    frames: Vec<(f64, String)>,
}

impl VtuSeries {
    /// A series in `dir` named `stem` (the directory must exist).
    pub fn new(dir: &Path, stem: &str) -> Self {
        Self {
            dir: dir.to_path_buf(),
            stem: stem.to_string(),
            frames: Vec::new(),
        }
    }

    /// The `.pvd` path.
    pub fn pvd_path(&self) -> PathBuf {
        self.dir.join(format!("{}.pvd", self.stem))
    }

    /// Number of frames written.
    pub fn len(&self) -> usize {
        self.frames.len()
    }

    /// Whether no frame was written.
    pub fn is_empty(&self) -> bool {
        self.frames.is_empty()
    }

    /// Writes the frame at time `t` (s) and rewrites the `.pvd` index.
    pub fn write_frame(
        &mut self,
        t: f64,
        mesh: &Mesh,
        displacement: &[[f64; 3]],
        velocity: &[[f64; 3]],
        cells: &[CellField<'_>],
    ) -> Result<PathBuf, ScenarioError> {
        let ne = mesh.solid_count();
        for f in cells {
            let (name, n) = match f {
                CellField::F64(n, v) => (n, v.len()),
                CellField::U8(n, v) => (n, v.len()),
            };
            if n != ne {
                return Err(ScenarioError::Internal(format!(
                    "cell field {name} has {n} values for {ne} elements"
                )));
            }
        }
        let name = format!("{}_{:04}.vtu", self.stem, self.frames.len());
        let path = self.dir.join(&name);
        let doc = frame_string(mesh, displacement, velocity, cells);
        std::fs::write(&path, doc).map_err(|e| ScenarioError::io(&path, e))?;
        self.frames.push((t, name));
        self.write_pvd()?;
        Ok(path)
    }

    fn write_pvd(&self) -> Result<(), ScenarioError> {
        let path = self.pvd_path();
        let mut s = String::from(
            "<?xml version=\"1.0\"?>\n<VTKFile type=\"Collection\" version=\"0.1\" byte_order=\"LittleEndian\">\n  <Collection>\n",
        );
        for (t, f) in &self.frames {
            s.push_str(&format!(
                "    <DataSet timestep=\"{t:.9e}\" group=\"\" part=\"0\" file=\"{f}\"/>\n"
            ));
        }
        s.push_str("  </Collection>\n</VTKFile>\n");
        let tmp = path.with_extension("pvd.tmp");
        let mut f = std::fs::File::create(&tmp).map_err(|e| ScenarioError::io(&tmp, e))?;
        f.write_all(s.as_bytes())
            .and_then(|_| f.flush())
            .map_err(|e| ScenarioError::io(&tmp, e))?;
        std::fs::rename(&tmp, &path).map_err(|e| ScenarioError::io(&path, e))
    }
}

/// The VTU document of one frame (see the module documentation).
pub fn frame_string(
    mesh: &Mesh,
    displacement: &[[f64; 3]],
    velocity: &[[f64; 3]],
    cells: &[CellField<'_>],
) -> String {
    let (nh, nt, nq) = (mesh.hex.len(), mesh.tet.len(), mesh.tet10.len());
    let mut out = String::from(
        "<?xml version=\"1.0\"?>\n<VTKFile type=\"UnstructuredGrid\" version=\"1.0\" byte_order=\"LittleEndian\" header_type=\"UInt64\">\n  <UnstructuredGrid>\n",
    );
    out.push_str(&format!(
        "    <Piece NumberOfPoints=\"{}\" NumberOfCells=\"{}\">\n      <Points>\n",
        mesh.nodes.len(),
        nh + nt + nq
    ));
    let pts = mesh
        .nodes
        .iter()
        .zip(displacement)
        .flat_map(|(x, u)| [x[0] + u[0], x[1] + u[1], x[2] + u[2]]);
    array(&mut out, "Float64", "Points", 3, &f64s(pts));
    out.push_str("      </Points>\n      <Cells>\n");
    let conn = mesh
        .hex
        .iter()
        .flat_map(|h| h.iter().map(|&n| n as i64))
        .chain(mesh.tet.iter().flat_map(|t| t.iter().map(|&n| n as i64)))
        .chain(mesh.tet10.iter().flat_map(|t| t.iter().map(|&n| n as i64)));
    array(&mut out, "Int64", "connectivity", 1, &i64s(conn));
    let linear_end = 8 * nh as i64 + 4 * nt as i64;
    let offsets = (1..=nh as i64)
        .map(|e| 8 * e)
        .chain((1..=nt as i64).map(|e| 8 * nh as i64 + 4 * e))
        .chain((1..=nq as i64).map(|e| linear_end + 10 * e));
    array(&mut out, "Int64", "offsets", 1, &i64s(offsets));
    let types: Vec<u8> = std::iter::repeat_n(12u8, nh)
        .chain(std::iter::repeat_n(10u8, nt))
        .chain(std::iter::repeat_n(24u8, nq))
        .collect();
    array(&mut out, "UInt8", "types", 1, &types);
    out.push_str("      </Cells>\n      <PointData Vectors=\"displacement\">\n");
    array(
        &mut out,
        "Float64",
        "displacement",
        3,
        &f64s(displacement.iter().flat_map(|u| u.iter().copied())),
    );
    array(
        &mut out,
        "Float64",
        "velocity",
        3,
        &f64s(velocity.iter().flat_map(|u| u.iter().copied())),
    );
    out.push_str("      </PointData>\n      <CellData>\n");
    for f in cells {
        match f {
            CellField::F64(name, v) => {
                array(&mut out, "Float64", name, 1, &f64s(v.iter().copied()))
            }
            CellField::U8(name, v) => array(&mut out, "UInt8", name, 1, v),
        }
    }
    out.push_str("      </CellData>\n    </Piece>\n  </UnstructuredGrid>\n</VTKFile>\n");
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn writes_frames_and_index() {
        let mesh = Mesh {
            nodes: vec![
                [0.0, 0.0, 0.0],
                [1.0, 0.0, 0.0],
                [0.0, 1.0, 0.0],
                [0.0, 0.0, 1.0],
            ],
            hex: vec![],
            hex_material: vec![],
            tet: vec![[0, 1, 2, 3]],
            tet_material: vec![0],
            ..Mesh::default()
        };
        let dir = tempfile::tempdir().unwrap();
        let mut s = VtuSeries::new(dir.path(), "run");
        let u = vec![[0.0; 3]; 4];
        let p = [5.0];
        s.write_frame(0.0, &mesh, &u, &u, &[CellField::F64("pressure", &p)])
            .unwrap();
        s.write_frame(1e-3, &mesh, &u, &u, &[CellField::U8("flag", &[1])])
            .unwrap();
        assert!(s
            .write_frame(2e-3, &mesh, &u, &u, &[CellField::U8("flag", &[1, 2])])
            .is_err());
        let pvd = std::fs::read_to_string(s.pvd_path()).unwrap();
        assert_eq!(pvd.matches("<DataSet").count(), 2);
        assert!(pvd.contains("file=\"run_0001.vtu\""));
        let f0 = std::fs::read_to_string(dir.path().join("run_0000.vtu")).unwrap();
        assert!(f0.contains("Name=\"pressure\"") && f0.contains("NumberOfCells=\"1\""));
    }

    /// Decodes the inline binary payload of the DataArray `name` (base64 of a UInt64 byte
    /// count then the data).
    fn payload(doc: &str, name: &str) -> Vec<u8> {
        let at = doc.find(&format!("Name=\"{name}\"")).unwrap();
        let start = doc[at..].find('>').unwrap() + at + 1;
        let end = doc[start..].find('<').unwrap() + start;
        let text: Vec<u8> = doc[start..end]
            .bytes()
            .filter(|b| !b.is_ascii_whitespace())
            .collect();
        let val = |c: u8| match c {
            b'A'..=b'Z' => c - b'A',
            b'a'..=b'z' => c - b'a' + 26,
            b'0'..=b'9' => c - b'0' + 52,
            b'+' => 62,
            _ => 63,
        };
        let mut bytes = Vec::new();
        for q in text.chunks(4) {
            let pad = q.iter().filter(|&&c| c == b'=').count();
            let v = q
                .iter()
                .map(|&c| if c == b'=' { 0 } else { val(c) as u32 })
                .fold(0u32, |a, x| (a << 6) | x);
            bytes.extend_from_slice(&v.to_be_bytes()[1..4 - pad]);
        }
        let n = u64::from_le_bytes(bytes[..8].try_into().unwrap()) as usize;
        bytes[8..8 + n].to_vec()
    }

    #[test]
    fn mixed_mesh_frames_have_quadratic_cells_after_the_linear_ones() {
        use crate::mesh::TET10_EDGES;
        let mut nodes = vec![
            [0.0, 0.0, 0.0],
            [1.0, 0.0, 0.0],
            [0.0, 1.0, 0.0],
            [0.0, 0.0, 1.0],
            [1.0, 1.0, 1.0],
        ];
        let corners = [1u32, 2, 3, 4];
        let mut q = [0u32; 10];
        q[..4].copy_from_slice(&corners);
        for (i, [a, b]) in TET10_EDGES.iter().enumerate() {
            let (xa, xb) = (nodes[corners[*a] as usize], nodes[corners[*b] as usize]);
            q[4 + i] = nodes.len() as u32;
            nodes.push([0, 1, 2].map(|c| 0.5 * (xa[c] + xb[c])));
        }
        let mesh = Mesh {
            nodes,
            tet: vec![[0, 1, 2, 3]],
            tet_material: vec![0],
            tet10: vec![q],
            tet10_material: vec![0],
            ..Mesh::default()
        };
        let u: Vec<[f64; 3]> = (0..11).map(|i| [i as f64, 0.0, 0.0]).collect();
        let doc = frame_string(&mesh, &u, &u, &[CellField::U8("structure", &[7, 9])]);
        assert!(doc.contains("NumberOfPoints=\"11\" NumberOfCells=\"2\""));
        assert_eq!(payload(&doc, "types"), [10, 24]);
        let i64s = |b: Vec<u8>| -> Vec<i64> {
            b.chunks(8)
                .map(|c| i64::from_le_bytes(c.try_into().unwrap()))
                .collect()
        };
        assert_eq!(i64s(payload(&doc, "offsets")), [4, 14]);
        let conn = i64s(payload(&doc, "connectivity"));
        assert_eq!(conn[..4], [0, 1, 2, 3]);
        assert_eq!(conn[4..], q.map(|n| n as i64));
        assert_eq!(payload(&doc, "structure"), [7, 9]);
        // Point data on every node, mid-edge nodes included.
        assert_eq!(payload(&doc, "displacement").len(), 11 * 3 * 8);
        let dir = tempfile::tempdir().unwrap();
        let mut s = VtuSeries::new(dir.path(), "mixed");
        assert!(s
            .write_frame(0.0, &mesh, &u, &u, &[CellField::U8("flag", &[1])])
            .is_err());
    }
}
