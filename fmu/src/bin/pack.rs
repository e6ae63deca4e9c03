//! `ecam-fmu-pack`: zip the FMUs from a built cdylib (run by `cargo xtask fmu`).
//!
//! ```text
//! ecam-fmu-pack --lib target/release/libecam_fmu.so --networks networks --out dist
//! ecam-fmu-pack --markdown          # the variable tables of docs/fmu.md
//! ecam-fmu-pack --native-run case.toml out.json   # Case::run() of the first case, as JSON
//! ```
//!
//! `--native-run` is the reference of the FMU tests: built in the same cargo invocation as the
//! cdylib, so both use the same ecam-core.
//!
//! Each `dist/<id>.fmu` holds `modelDescription.xml` (generated from the variable table),
//! `binaries/linux64/<id>.so` (the same cdylib for both ids), `resources/<network>/road.toml`
//! for every network, and `documentation/index.html`.

use ecam_fmu::variables::{documentation_html, model_description, FmuKind};
use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use zip::write::SimpleFileOptions;

fn pack(kind: FmuKind, lib: &[u8], networks: &Path, out: &Path) -> Result<PathBuf, String> {
    let id = kind.model_identifier();
    let path = out.join(format!("{id}.fmu"));
    let tmp = out.join(format!("{id}.fmu.tmp"));
    let f = std::fs::File::create(&tmp).map_err(|e| format!("{}: {e}", tmp.display()))?;
    let mut z = zip::ZipWriter::new(f);
    let opts = SimpleFileOptions::default()
        .compression_method(zip::CompressionMethod::Deflated)
        .unix_permissions(0o644);
    let mut add = |name: &str, data: &[u8], mode: u32| -> Result<(), String> {
        z.start_file(name, opts.unix_permissions(mode))
            .map_err(|e| format!("{name}: {e}"))?;
        z.write_all(data).map_err(|e| format!("{name}: {e}"))
    };
    add("modelDescription.xml", model_description(kind).as_bytes(), 0o644)?;
    add(&format!("binaries/linux64/{id}.so"), lib, 0o755)?;
    add("documentation/index.html", documentation_html(kind).as_bytes(), 0o644)?;
    if kind == FmuKind::Controller {
        let mut dirs: Vec<PathBuf> = std::fs::read_dir(networks)
            .map_err(|e| format!("{}: {e}", networks.display()))?
            .filter_map(|e| e.ok().map(|e| e.path()))
            .filter(|p| p.join("road.toml").is_file())
            .collect();
        dirs.sort();
        for d in dirs {
            let name = d.file_name().and_then(|n| n.to_str()).ok_or("bad network name")?.to_string();
            let text = std::fs::read(d.join("road.toml")).map_err(|e| format!("{}: {e}", d.display()))?;
            add(&format!("resources/{name}/road.toml"), &text, 0o644)?;
        }
    } else {
        add("resources/README.txt", b"The vehicle FMU needs no resources.\n", 0o644)?;
    }
    z.finish().map_err(|e| format!("{}: {e}", tmp.display()))?;
    std::fs::rename(&tmp, &path).map_err(|e| format!("{}: {e}", path.display()))?;
    Ok(path)
}

fn main() -> ExitCode {
    let args: Vec<String> = std::env::args().skip(1).collect();
    if args.first().map(String::as_str) == Some("--markdown") {
        print!("{}", ecam_fmu::variables::markdown_tables());
        return ExitCode::SUCCESS;
    }
    if args.first().map(String::as_str) == Some("--native-run") {
        let (Some(case), Some(out)) = (args.get(1), args.get(2)) else {
            eprintln!("usage: ecam-fmu-pack --native-run <case.toml> <out.json>");
            return ExitCode::from(2);
        };
        let run = || -> Result<(), String> {
            let cases = ecam_core::scenario::load(Path::new(case)).map_err(|e| e.to_string())?;
            let c = cases.first().ok_or("no case in the file")?;
            let r = c.run().map_err(|e| format!("{case}: {e}"))?;
            let text = serde_json::to_string(&r).map_err(|e| e.to_string())?;
            std::fs::write(out, text).map_err(|e| format!("{out}: {e}"))
        };
        return match run() {
            Ok(()) => ExitCode::SUCCESS,
            Err(e) => {
                eprintln!("ecam-fmu-pack: {e}");
                ExitCode::FAILURE
            }
        };
    }
    let get = |flag: &str| args.iter().position(|a| a == flag).and_then(|i| args.get(i + 1)).map(PathBuf::from);
    let (Some(lib), Some(networks), Some(out)) = (get("--lib"), get("--networks"), get("--out")) else {
        eprintln!("usage: ecam-fmu-pack --lib <libecam_fmu.so> --networks <dir> --out <dir> | --markdown");
        return ExitCode::from(2);
    };
    let run = || -> Result<(), String> {
        let bytes = std::fs::read(&lib).map_err(|e| format!("{}: {e}", lib.display()))?;
        std::fs::create_dir_all(&out).map_err(|e| format!("{}: {e}", out.display()))?;
        for k in FmuKind::ALL {
            let p = pack(k, &bytes, &networks, &out)?;
            println!("wrote {} (GUID {})", p.display(), k.guid());
        }
        Ok(())
    };
    match run() {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("ecam-fmu-pack: {e}");
            ExitCode::FAILURE
        }
    }
}
