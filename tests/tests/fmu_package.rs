//! The packaged FMUs (`scripts/build-fmus.sh`): the zip layout the standard asks for, and a
//! `modelDescription.xml` that is exactly what the variable table generates, so the XML and the get/set
//! code cannot drift apart.

use std::io::Read;
use std::process::Command;
use tspvc_fmu::controller::ControllerFmu;
use tspvc_fmu::plant::PlantFmu;
use tspvc_fmu::xml;
use tspvc_tests::host::{parse_variables, FUNCTIONS};
use tspvc_tests::paths::{fmu, repo_root, CONTROLLER, PLANT};

fn entries(id: &str) -> Vec<(String, zip::CompressionMethod, Option<u32>, Vec<u8>)> {
    let f = std::fs::File::open(fmu(id)).unwrap();
    let mut z = zip::ZipArchive::new(f).unwrap();
    (0..z.len())
        .map(|i| {
            let mut e = z.by_index(i).unwrap();
            let mut data = Vec::new();
            e.read_to_end(&mut data).unwrap();
            (
                e.name().unwrap().to_string(),
                e.compression(),
                e.unix_mode(),
                data,
            )
        })
        .collect()
}

fn expected_xml(id: &str) -> String {
    match id {
        CONTROLLER => xml::model_description::<ControllerFmu>(),
        _ => xml::model_description::<PlantFmu>(),
    }
}

#[test]
fn the_zip_layout_is_the_standards() {
    for id in [CONTROLLER, PLANT] {
        let e = entries(id);
        let names: Vec<&str> = e.iter().map(|x| x.0.as_str()).collect();
        let so = format!("binaries/linux64/{id}.so");
        assert_eq!(
            names,
            [
                "modelDescription.xml",
                so.as_str(),
                "documentation/LICENSE.txt",
                "resources/panda.toml"
            ],
            "{id}"
        );
        for (name, method, mode, _) in &e {
            assert_eq!(*method, zip::CompressionMethod::Deflated, "{name}");
            assert!(!name.contains('\\') && !name.starts_with('/') && !name.starts_with('.'));
            let mode = mode.expect("unix mode recorded");
            assert_ne!(mode & 0o170000, 0o120000, "{name} is a symlink");
        }
        let get = |n: &str| &e.iter().find(|x| x.0 == n).unwrap().3;
        let panda = std::fs::read(repo_root().join("controller/models/panda.toml")).unwrap();
        assert_eq!(get("resources/panda.toml"), &panda);
        let lic = String::from_utf8(get("documentation/LICENSE.txt").clone()).unwrap();
        assert!(lic.contains("MIT OR Apache-2.0"));
        // The shared object is named after the modelIdentifier of the XML.
        let md = String::from_utf8(get("modelDescription.xml").clone()).unwrap();
        assert!(md.contains(&format!("modelIdentifier=\"{id}\"")));
        assert!(!get(&so).is_empty());
    }
}

#[test]
fn the_model_description_is_generated_from_the_variable_table() {
    for id in [CONTROLLER, PLANT] {
        let e = entries(id);
        let md = String::from_utf8(e[0].3.clone()).unwrap();
        assert_eq!(
            md,
            expected_xml(id),
            "{id}: the packaged XML is not the table's"
        );
        // Value reference = position in the table, unique across types; names unique.
        let vars = parse_variables(&md);
        for (i, v) in vars.iter().enumerate() {
            assert_eq!(v.vr as usize, i, "{}", v.name);
        }
        let mut names: Vec<&str> = vars.iter().map(|v| v.name.as_str()).collect();
        names.sort();
        names.dedup();
        assert_eq!(names.len(), vars.len());
        // Start values exactly for parameters and inputs; no NaN or INF anywhere.
        for v in &vars {
            let wants_start = v.causality == "parameter" || v.causality == "input";
            assert_eq!(v.start.is_some(), wants_start, "{}", v.name);
        }
        assert!(!md.contains("inf\"") && !md.contains("NaN"));
        let guid = match id {
            CONTROLLER => xml::guid::<ControllerFmu>(),
            _ => xml::guid::<PlantFmu>(),
        };
        assert!(md.contains(&format!("guid=\"{guid}\"")));
    }
    // Different tables, different GUIDs.
    assert_ne!(xml::guid::<ControllerFmu>(), xml::guid::<PlantFmu>());
}

#[test]
fn the_shared_objects_export_exactly_the_34_functions() {
    for id in [CONTROLLER, PLANT] {
        let dir = std::env::temp_dir().join(format!("tspvc-fmu-nm-{}-{id}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let so = dir.join(format!("{id}.so"));
        let e = entries(id);
        std::fs::write(&so, &e.iter().find(|x| x.0.ends_with(".so")).unwrap().3).unwrap();
        let out = Command::new("nm")
            .args(["-D", "--defined-only"])
            .arg(&so)
            .output()
            .expect("nm (binutils) runs");
        assert!(out.status.success());
        let mut syms: Vec<String> = String::from_utf8_lossy(&out.stdout)
            .lines()
            .filter_map(|l| l.split_whitespace().nth(2).map(str::to_string))
            .collect();
        syms.sort();
        let mut want: Vec<String> = FUNCTIONS.iter().map(|s| s.to_string()).collect();
        want.sort();
        assert_eq!(syms, want, "{id}");
        let _ = std::fs::remove_dir_all(&dir);
    }
}
