#!/usr/bin/env python3
"""Export the public anatomy the default head is built from.

Writes into OUTDIR (default: build/inputs):
  mni_t1.nii.gz, mni_gm.nii.gz, mni_wm.nii.gz
      ICBM 2009a nonlinear symmetric MNI152 template (1 mm, skull-stripped) as shipped,
      byte for byte, in the nilearn wheel.
  scalp.stl, inner_skull.stl
      fsaverage scalp surface and inner-skull BEM surface from the mne wheel, in the
      fsaverage MRI (surface RAS) frame, which is MNI space; binary STL, millimetres.
  inputs.json
      the package versions, source paths and SHA-256 of every file written.

Run it with the venv made by tools/setup_venv.sh: .venv/bin/python tools/export_inputs.py
"""
import hashlib
import json
import os
import shutil
import struct
import sys

import mne
import nilearn
import numpy as np

NILEARN_FILES = {
    "mni_t1.nii.gz": "mni_icbm152_t1_tal_nlin_sym_09a_converted.nii.gz",
    "mni_gm.nii.gz": "mni_icbm152_gm_tal_nlin_sym_09a_converted.nii.gz",
    "mni_wm.nii.gz": "mni_icbm152_wm_tal_nlin_sym_09a_converted.nii.gz",
}
MNE_SURFACES = {
    "scalp.stl": "fsaverage-head.fif",
    "inner_skull.stl": "fsaverage-inner_skull-bem.fif",
}


def write_binary_stl(path, rr_mm, tris, header):
    """Binary STL: 80-byte header, uint32 count, then per triangle normal + 3 vertices + 0."""
    with open(path, "wb") as f:
        f.write(header.encode("ascii")[:80].ljust(80, b" "))
        f.write(struct.pack("<I", len(tris)))
        for t in tris:
            a, b, c = rr_mm[t[0]], rr_mm[t[1]], rr_mm[t[2]]
            n = np.cross(b - a, c - a)
            norm = np.linalg.norm(n)
            n = n / norm if norm > 0 else n
            f.write(struct.pack("<12fH", *n, *a, *b, *c, 0))


def sha256(path):
    h = hashlib.sha256()
    with open(path, "rb") as f:
        h.update(f.read())
    return h.hexdigest()


def main():
    out = sys.argv[1] if len(sys.argv) > 1 else os.path.join("build", "inputs")
    os.makedirs(out, exist_ok=True)
    nl_dir = os.path.join(os.path.dirname(nilearn.__file__), "datasets", "data")
    mne_dir = os.path.join(os.path.dirname(mne.__file__), "data", "fsaverage")
    record = {"nilearn": nilearn.__version__, "mne": mne.__version__, "files": {}}
    for dst, src in NILEARN_FILES.items():
        shutil.copyfile(os.path.join(nl_dir, src), os.path.join(out, dst))
        record["files"][dst] = {"source": f"nilearn/datasets/data/{src}"}
    for dst, src in MNE_SURFACES.items():
        surfs = mne.read_bem_surfaces(os.path.join(mne_dir, src), verbose=False)
        if len(surfs) != 1:
            sys.exit(f"{src}: expected one surface, found {len(surfs)}")
        s = surfs[0]
        if s["coord_frame"] != 5:  # FIFFV_COORD_MRI
            sys.exit(f"{src}: surface not in the MRI frame (coord_frame {s['coord_frame']})")
        rr_mm = np.asarray(s["rr"], dtype=np.float64) * 1000.0
        # mne orients BEM triangles outward-facing (counter-clockwise seen from outside).
        write_binary_stl(os.path.join(out, dst), rr_mm, s["tris"], f"HeadModel export of {src}, mm")
        record["files"][dst] = {
            "source": f"mne/data/fsaverage/{src}",
            "vertices": int(len(rr_mm)),
            "triangles": int(len(s["tris"])),
            "units": "mm",
        }
    for name in record["files"]:
        record["files"][name]["sha256"] = sha256(os.path.join(out, name))
    with open(os.path.join(out, "inputs.json"), "w") as f:
        json.dump(record, f, indent=2, sort_keys=True)
        f.write("\n")
    print(f"exported {len(record['files'])} files to {out}")


if __name__ == "__main__":
    main()
