//! The one face classifier of both routes.
//!
//! Each route enumerates the faces of its elements once (voxel faces on the hex route,
//! tetrahedron faces on the tet route) as pairs `(me, other)`: `me` the element and
//! local face on one side, `other` the element and local face on the other side, or
//! `None` when the face lies on the boundary of the mesh. [`classify_faces`] turns that
//! stream into
//!
//! * exterior facets (`other = None`), on `me`'s face, normal pointing out of the mesh;
//! * interface facets between two structures `a < b`, on the face of the element of the
//!   lower id `a`, so the normal points from `a` into `b`, grouped by the pair;
//! * membrane shells from the resolved membrane rules, on the face of the rule's `a`
//!   side (normal away from `a`).
//!
//! The face abstraction is [`FaceNodes`]: a quadrilateral on the hex route, a triangle on
//! the tet route, given by the route's `face_nodes(element, local face)`.

use std::collections::BTreeMap;

use super::hex::Rule;
use super::model::{FaceNodes, Facet, InterfaceSurface, Shell};

/// One side of an element face.
#[derive(Clone, Copy)]
pub(crate) struct Side {
    /// The element.
    pub(crate) e: u32,
    /// Its (merged) structure id.
    pub(crate) label: u8,
    /// Its compartment id (0 without a compartment volume).
    pub(crate) comp: u8,
    /// The local face of `e` on this face.
    pub(crate) face: u8,
}

/// Exterior facets, interface surfaces (ascending `(a, b)`) and shells per rule.
pub(crate) type Faces = (Vec<Facet>, Vec<InterfaceSurface>, Vec<Vec<Shell>>);

/// Classify the faces of `faces` (each face exactly once, see the module documentation);
/// `face_nodes(e, f)` gives the nodes of local face `f` of element `e`, outward from `e`,
/// and `nodes` the node coordinates (m) for normals and areas. Output order follows the
/// input order, so it is deterministic.
pub(crate) fn classify_faces(
    faces: impl Iterator<Item = (Side, Option<Side>)>,
    face_nodes: impl Fn(u32, u8) -> FaceNodes,
    nodes: &[[f64; 3]],
    rules: &[Rule],
) -> Faces {
    let facet = |s: Side| {
        let n = face_nodes(s.e, s.face);
        let (normal, area) = n.normal_area(nodes);
        Facet {
            element: s.e,
            face: s.face,
            nodes: n,
            normal,
            area,
        }
    };
    let shell = |a: Side, b: Option<Side>, id: u8| Shell {
        nodes: face_nodes(a.e, a.face),
        structure: id,
        element_a: a.e,
        element_b: b.map(|x| x.e),
    };
    let mut exterior = Vec::new();
    let mut inter: BTreeMap<(u8, u8), Vec<Facet>> = BTreeMap::new();
    let mut shells: Vec<Vec<Shell>> = rules.iter().map(|_| Vec::new()).collect();
    for (me, other) in faces {
        match other {
            None => exterior.push(facet(me)),
            Some(o) if o.label != me.label => {
                let (lo, hi) = if me.label < o.label { (me, o) } else { (o, me) };
                inter
                    .entry((lo.label, hi.label))
                    .or_default()
                    .push(facet(lo));
            }
            Some(_) => {}
        }
        for (r, rule) in rules.iter().enumerate() {
            match rule.a_side(me, other) {
                Some(true) => shells[r].push(shell(me, other, rule.id)),
                Some(false) => {
                    let o = other.expect("a rule's a side off the mesh has no b side");
                    shells[r].push(shell(o, Some(me), rule.id));
                }
                None => {}
            }
        }
    }
    let interfaces = inter
        .into_iter()
        .map(|((a, b), facets)| InterfaceSurface { a, b, facets })
        .collect();
    (exterior, interfaces, shells)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn side(e: u32, label: u8, face: u8) -> Side {
        Side {
            e,
            label,
            comp: 0,
            face,
        }
    }

    #[test]
    fn triangles_and_quads_classify_alike() {
        // Two unit-square faces (quads) and the same as triangles: a boundary face of
        // element 0 (label 5), an interface 5|3 seen from the label-5 element, and an
        // interior face 5|5 that yields nothing.
        let nodes = [
            [0.0, 0.0, 0.0],
            [1.0, 0.0, 0.0],
            [1.0, 1.0, 0.0],
            [0.0, 1.0, 0.0],
        ];
        let stream = || {
            vec![
                (side(0, 5, 0), None),
                (side(0, 5, 1), Some(side(1, 3, 2))),
                (side(0, 5, 2), Some(side(2, 5, 3))),
            ]
            .into_iter()
        };
        for quad in [true, false] {
            let fnodes = |_e: u32, _f: u8| {
                if quad {
                    FaceNodes::Quad([0, 1, 2, 3])
                } else {
                    FaceNodes::Tri([0, 1, 2])
                }
            };
            let (ext, inter, shells) = classify_faces(stream(), fnodes, &nodes, &[]);
            assert_eq!(ext.len(), 1);
            assert_eq!((ext[0].element, ext[0].face), (0, 0));
            let area = if quad { 1.0 } else { 0.5 };
            assert!((ext[0].area - area).abs() < 1e-15);
            assert_eq!(ext[0].normal, [0.0, 0.0, 1.0]);
            assert_eq!(inter.len(), 1);
            assert_eq!((inter[0].a, inter[0].b), (3, 5));
            // On the lower id's element (1, face 2).
            assert_eq!(inter[0].facets.len(), 1);
            assert_eq!(
                (inter[0].facets[0].element, inter[0].facets[0].face),
                (1, 2)
            );
            assert!(shells.is_empty());
        }
    }
}
