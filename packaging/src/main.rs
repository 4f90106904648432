//! Builds the release cdylib and writes `target/fmu/EvPropulsion.fmu`:
//! `modelDescription.xml`, `binaries/linux64/EvPropulsion.so`, `resources/params/*.toml` and
//! `documentation/index.html`. The description and documentation are the ones build.rs generated
//! for exactly this library build (found through cargo's JSON messages), so they cannot drift.
//!
//! Usage: `cargo run -p packaging [-- --profile release|dev]` (make fmu).

use std::io::{BufRead, BufReader, Write};
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};

use zip::write::SimpleFileOptions;

fn main() {
    if let Err(e) = run() {
        eprintln!("packaging: {e}");
        std::process::exit(1);
    }
}

fn run() -> Result<(), String> {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).parent().ok_or("no workspace root")?.to_path_buf();
    let args: Vec<String> = std::env::args().collect();
    let profile =
        args.iter().position(|a| a == "--profile").and_then(|i| args.get(i + 1)).map_or("release", |s| s.as_str());
    let (so, out_dir) = build(&root, profile)?;
    let fmu_dir = root.join("target").join("fmu");
    std::fs::create_dir_all(&fmu_dir).map_err(|e| format!("{}: {e}", fmu_dir.display()))?;
    let fmu = fmu_dir.join("EvPropulsion.fmu");

    let read = |p: &Path| std::fs::read(p).map_err(|e| format!("{}: {e}", p.display()));
    let mut entries: Vec<(String, Vec<u8>)> = vec![
        ("modelDescription.xml".into(), read(&out_dir.join("modelDescription.xml"))?),
        ("binaries/linux64/EvPropulsion.so".into(), read(&so)?),
        ("documentation/index.html".into(), read(&out_dir.join("index.html"))?),
    ];
    let mut params: Vec<PathBuf> = std::fs::read_dir(root.join("params"))
        .map_err(|e| format!("params/: {e}"))?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|x| x == "toml"))
        .collect();
    params.sort();
    for p in &params {
        let name = p.file_name().unwrap().to_string_lossy();
        entries.push((format!("resources/params/{name}"), read(p)?));
    }

    let file = std::fs::File::create(&fmu).map_err(|e| format!("{}: {e}", fmu.display()))?;
    let mut zip = zip::ZipWriter::new(file);
    // fixed time stamps: the same build gives the same archive
    let opts = SimpleFileOptions::default()
        .compression_method(zip::CompressionMethod::Deflated)
        .last_modified_time(zip::DateTime::default());
    for (name, data) in &entries {
        zip.start_file(name.as_str(), opts).map_err(|e| e.to_string())?;
        zip.write_all(data).map_err(|e| e.to_string())?;
    }
    zip.finish().map_err(|e| e.to_string())?;
    std::fs::write(fmu_dir.join("modelDescription.xml"), &entries[0].1).map_err(|e| e.to_string())?;
    let size = std::fs::metadata(&fmu).map(|m| m.len()).unwrap_or(0);
    println!("wrote {} ({} files, {:.1} KiB, profile {profile})", fmu.display(), entries.len(), size as f64 / 1024.0);
    Ok(())
}

/// Runs cargo for the library and returns (path of the .so, OUT_DIR of its build script).
fn build(root: &Path, profile: &str) -> Result<(PathBuf, PathBuf), String> {
    let cargo = std::env::var("CARGO").unwrap_or_else(|_| "cargo".into());
    let mut cmd = Command::new(cargo);
    cmd.current_dir(root).args(["build", "-p", "ev_propulsion", "--lib", "--message-format=json-render-diagnostics"]);
    if profile == "release" {
        cmd.arg("--release");
    } else {
        cmd.args(["--profile", profile]);
    }
    let mut child = cmd.stdout(Stdio::piped()).spawn().map_err(|e| format!("cannot run cargo: {e}"))?;
    let stdout = child.stdout.take().ok_or("no stdout")?;
    let (mut so, mut out_dir) = (None, None);
    for line in BufReader::new(stdout).lines() {
        let line = line.map_err(|e| e.to_string())?;
        let Ok(msg) = serde_json::from_str::<serde_json::Value>(&line) else { continue };
        let pkg = msg["package_id"].as_str().unwrap_or("");
        if !pkg.contains("ev_propulsion") && !pkg.contains("main#") {
            continue;
        }
        match msg["reason"].as_str() {
            Some("compiler-artifact")
                if msg["target"]["kind"].as_array().is_some_and(|k| k.iter().any(|k| k == "cdylib")) =>
            {
                so = msg["filenames"]
                    .as_array()
                    .and_then(|f| f.iter().filter_map(|f| f.as_str()).find(|f| f.ends_with(".so")))
                    .map(PathBuf::from);
            }
            Some("build-script-executed") => out_dir = msg["out_dir"].as_str().map(PathBuf::from),
            _ => {}
        }
    }
    let status = child.wait().map_err(|e| e.to_string())?;
    if !status.success() {
        return Err(format!("cargo build failed ({status})"));
    }
    Ok((so.ok_or("cargo reported no cdylib")?, out_dir.ok_or("cargo reported no build-script OUT_DIR")?))
}
