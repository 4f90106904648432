//! Merging the binaries of another build into the FMU: fake FMUs and libraries in a temp dir
//! (headers just long enough for the format check, plus the GUID the real library holds).

use std::io::Read;
use std::path::{Path, PathBuf};

use packaging::fmu::{self, Binaries, Description};
use packaging::platform::{self, Platform};

const GUID: &str = "{211bb71b-8c30-d61f-83f9-ac9598bd7a6e}";

fn xml(guid: &str, model_identifier: &str) -> Vec<u8> {
    format!(
        "<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n<fmiModelDescription fmiVersion=\"2.0\" \
         modelName=\"EvPropulsion\" guid=\"{guid}\">\n  <CoSimulation modelIdentifier=\"{model_identifier}\" \
         needsExecutionTool=\"false\"/>\n</fmiModelDescription>\n"
    )
    .into_bytes()
}

/// A minimal ELF shared object (x86-64) or PE DLL (x64) header followed by `text`.
fn library(os: platform::Os, text: &str) -> Vec<u8> {
    let mut b = vec![0u8; 0x80 + 24];
    match os {
        platform::Os::Linux => {
            b[..4].copy_from_slice(b"\x7fELF");
            b[4] = 2;
            b[5] = 1;
            b[16..18].copy_from_slice(&3u16.to_le_bytes());
            b[18..20].copy_from_slice(&0x3eu16.to_le_bytes());
        }
        platform::Os::Windows => {
            b[..2].copy_from_slice(b"MZ");
            b[0x3c..0x40].copy_from_slice(&0x80u32.to_le_bytes());
            b[0x80..0x84].copy_from_slice(b"PE\0\0");
            b[0x84..0x86].copy_from_slice(&0x8664u16.to_le_bytes());
            b[0x84 + 18..0x84 + 20].copy_from_slice(&0x2022u16.to_le_bytes());
        }
        platform::Os::Darwin => unimplemented!(),
    }
    b.extend_from_slice(text.as_bytes());
    b
}

fn temp_dir(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("packaging-merge-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn local() -> (Description, Vec<u8>, Binaries) {
    let xml = xml(GUID, "EvPropulsion");
    let p = Platform::from_triple("x86_64-unknown-linux-gnu").unwrap();
    let b = Binaries {
        folder: p.folder,
        files: vec![(p.fmu_path("EvPropulsion"), library(platform::Os::Linux, &format!("linux {GUID}")))],
        origin: "this build".into(),
    };
    (Description::parse(&xml).unwrap(), xml, b)
}

/// An FMU from "another machine": `xml` and the given binaries.
fn other_fmu(dir: &Path, xml: Vec<u8>, binaries: &[(&str, Vec<u8>)]) -> PathBuf {
    let path = dir.join("other.fmu");
    let mut entries = vec![("modelDescription.xml".to_string(), xml)];
    entries.extend(binaries.iter().map(|(n, b)| (n.to_string(), b.clone())));
    entries.push(("documentation/index.html".into(), b"<html/>".to_vec()));
    fmu::write(&path, &entries).unwrap();
    path
}

fn read_zip(path: &Path) -> Vec<(String, Vec<u8>)> {
    let mut z = zip::ZipArchive::new(std::fs::File::open(path).unwrap()).unwrap();
    (0..z.len())
        .map(|i| {
            let mut f = z.by_index(i).unwrap();
            let mut v = Vec::new();
            f.read_to_end(&mut v).unwrap();
            (f.name().unwrap().into_owned(), v)
        })
        .collect()
}

#[test]
fn a_win64_fmu_of_the_same_build_is_merged_and_the_xml_is_unchanged() {
    let dir = temp_dir("win64");
    let (desc, xml, local) = local();
    let dll = library(platform::Os::Windows, &format!("windows {GUID}"));
    let other = other_fmu(&dir, xml.clone(), &[("binaries/win64/EvPropulsion.dll", dll.clone())]);

    let (found, notes) = fmu::read_merge(&other, &desc, &xml).unwrap();
    assert!(notes.is_empty(), "{notes:?}");
    let (binaries, notes) = fmu::join(vec![local], found, false);
    assert!(notes.is_empty(), "{notes:?}");
    let rest = vec![("documentation/index.html".to_string(), b"doc".to_vec())];
    let merged = dir.join("EvPropulsion.fmu");
    fmu::write(&merged, &fmu::entries(xml.clone(), binaries, rest)).unwrap();

    let got = read_zip(&merged);
    let names: Vec<&str> = got.iter().map(|(n, _)| n.as_str()).collect();
    assert_eq!(
        names,
        [
            "modelDescription.xml",
            "binaries/linux64/EvPropulsion.so",
            "binaries/win64/EvPropulsion.dll",
            "documentation/index.html"
        ]
    );
    assert_eq!(got[0].1, xml);
    assert_eq!(got[2].1, dll);
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn a_guid_mismatch_is_refused() {
    let dir = temp_dir("guid");
    let (desc, xml, _) = local();
    let old = "{00000000-1111-2222-3333-444444444444}";
    let dll = library(platform::Os::Windows, old);
    let other = other_fmu(&dir, self::xml(old, "EvPropulsion"), &[("binaries/win64/EvPropulsion.dll", dll)]);
    let e = fmu::read_merge(&other, &desc, &xml).unwrap_err();
    assert!(e.contains(&format!("has guid {old}, this build's has {GUID}")), "{e}");
    assert!(e.contains("would not match this build's modelDescription.xml"), "{e}");
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn a_model_identifier_mismatch_is_refused() {
    let dir = temp_dir("identifier");
    let (desc, xml, _) = local();
    let dll = library(platform::Os::Windows, GUID);
    let other = other_fmu(&dir, self::xml(GUID, "Other"), &[("binaries/win64/Other.dll", dll)]);
    let e = fmu::read_merge(&other, &desc, &xml).unwrap_err();
    assert!(e.ends_with("its modelIdentifier is Other, this build's is EvPropulsion"), "{e}");
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn a_platform_in_both_keeps_the_local_build_unless_merged_is_preferred() {
    let dir = temp_dir("both");
    let (desc, xml, _) = local();
    let theirs = library(platform::Os::Linux, &format!("theirs {GUID}"));
    let other = other_fmu(&dir, xml.clone(), &[("binaries/linux64/EvPropulsion.so", theirs.clone())]);

    let (found, _) = fmu::read_merge(&other, &desc, &xml).unwrap();
    let (binaries, notes) = fmu::join(vec![local().2], found, false);
    assert_eq!(binaries.len(), 1);
    assert_eq!(binaries[0].origin, "this build");
    assert_eq!(notes.len(), 1);
    assert!(notes[0].starts_with("binaries/linux64/: kept the one from this build, not the one from "), "{notes:?}");
    assert!(notes[0].ends_with("(--prefer-merged takes the merged one)"), "{notes:?}");

    let (found, _) = fmu::read_merge(&other, &desc, &xml).unwrap();
    let (binaries, notes) = fmu::join(vec![local().2], found, true);
    assert_eq!(binaries[0].files[0].1, theirs);
    assert!(notes[0].ends_with("not the one from this build"), "{notes:?}");
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn a_library_file_in_a_platform_folder_is_merged() {
    let dir = temp_dir("file");
    let (desc, xml, _) = local();
    let win64 = dir.join("binaries").join("win64");
    std::fs::create_dir_all(&win64).unwrap();
    let dll = win64.join("EvPropulsion.dll");
    std::fs::write(&dll, library(platform::Os::Windows, GUID)).unwrap();
    let (found, _) = fmu::read_merge(&dll, &desc, &xml).unwrap();
    assert_eq!(found.len(), 1);
    assert_eq!(found[0].folder.name, "win64");
    assert_eq!(found[0].files[0].0, "binaries/win64/EvPropulsion.dll");

    // the name must be the modelIdentifier's
    let cargo_name = win64.join("ev_propulsion.dll");
    std::fs::copy(&dll, &cargo_name).unwrap();
    let e = fmu::read_merge(&cargo_name, &desc, &xml).unwrap_err();
    assert!(e.ends_with("a library in win64/ must be named EvPropulsion.dll (the modelIdentifier)"), "{e}");
    // from another build: no GUID of this one inside
    std::fs::write(&dll, library(platform::Os::Windows, "{another-guid}")).unwrap();
    let e = fmu::read_merge(&dll, &desc, &xml).unwrap_err();
    assert!(e.contains(&format!("does not contain this build's GUID {GUID}")), "{e}");
    // a Linux library in win64/
    std::fs::write(&dll, library(platform::Os::Linux, GUID)).unwrap();
    let e = fmu::read_merge(&dll, &desc, &xml).unwrap_err();
    assert!(e.contains("is a Linux library for [X86_64], but binaries/win64 holds Windows libraries"), "{e}");
    // not in a platform folder
    let loose = dir.join("EvPropulsion.dll");
    std::fs::write(&loose, library(platform::Os::Windows, GUID)).unwrap();
    let e = fmu::read_merge(&loose, &desc, &xml).unwrap_err();
    assert!(e.contains("neither an FMU nor a library in a platform folder binaries/<platform>/"), "{e}");
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn an_fmu_with_an_unknown_platform_folder_or_no_binaries_is_refused() {
    let dir = temp_dir("unknown");
    let (desc, xml, _) = local();
    let so = library(platform::Os::Linux, GUID);
    let other = other_fmu(&dir, xml.clone(), &[("binaries/x86_64-linux/EvPropulsion.so", so)]);
    let e = fmu::read_merge(&other, &desc, &xml).unwrap_err();
    assert!(e.contains("unknown platform folder x86_64-linux (known: linux64, linux32, win64"), "{e}");
    let other = other_fmu(&dir, xml.clone(), &[]);
    let e = fmu::read_merge(&other, &desc, &xml).unwrap_err();
    assert!(e.ends_with("has no binaries/<platform>/ folder"), "{e}");
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn one_platform_keeps_the_archive_order_of_before() {
    // modelDescription.xml, the library, then documentation and resources as given
    let (_, xml, local) = local();
    let rest = vec![("documentation/index.html".to_string(), vec![]), ("resources/params/a.toml".to_string(), vec![])];
    let (binaries, _) = fmu::join(vec![local], vec![], false);
    let names: Vec<String> = fmu::entries(xml, binaries, rest).into_iter().map(|(n, _)| n).collect();
    assert_eq!(
        names,
        [
            "modelDescription.xml",
            "binaries/linux64/EvPropulsion.so",
            "documentation/index.html",
            "resources/params/a.toml"
        ]
    );
}
