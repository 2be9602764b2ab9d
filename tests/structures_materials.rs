//! The structure table and the material library agree: one default material per structure,
//! every material key exists, every membrane has a thickness.

use headmodel::anatomy::StructureTable;
use headmodel::material::MaterialLibrary;

#[test]
fn every_structure_maps_to_the_same_existing_material_in_both_files() {
    let table = StructureTable::default_table();
    let lib = MaterialLibrary::default();
    assert_eq!(lib.structures().len(), table.structures().len());
    for s in table.structures() {
        let (key, _) = lib
            .material_for_structure(&s.key)
            .unwrap_or_else(|e| panic!("{}: {e}", s.key));
        assert_eq!(
            key, s.material,
            "{}: materials.json and structures.json disagree",
            s.key
        );
        assert!(
            lib.get(&s.material).is_ok(),
            "{}: unknown material {}",
            s.key,
            s.material
        );
        if s.is_membrane() {
            let t = lib
                .membrane_thickness(&s.key)
                .unwrap_or_else(|| panic!("{}: no membrane thickness", s.key));
            assert!(t > 0.0 && t < 0.005, "{}: thickness {t} m", s.key);
        }
    }
}
