//! `ecam-fmu-pack`: zip the FMUs from a built cdylib (run by `cargo xtask fmu`).
//!
//! ```text
//! ecam-fmu-pack --lib <libecam_fmu.so> --networks networks --out dist
//! ecam-fmu-pack --markdown                           # the variable tables of docs/fmu.md
//! ecam-fmu-pack --native-run case.toml out.json      # Case::run() of the first case, as JSON
//! ecam-fmu-pack --native-coop-run case.toml out.json # its cooperative run (ego + `cooperative`)
//! ```
//!
//! The native runs are the references of the FMU tests: built in the same cargo invocation as
//! the cdylib, so both use the same ecam-core.
//!
//! Each `dist/<id>.fmu` holds `modelDescription.xml` (generated from the variable table),
//! `binaries/linux64/<id>.so` (the same cdylib for both ids), `resources/<network>/road.toml`
//! for every network, and `documentation/index.html`.

use ecam_fmu::kind::markdown_tables;
use ecam_fmu::variables::describe::{documentation_html, model_description};
use ecam_fmu::FmuKind;
use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use zip::write::SimpleFileOptions;

#[derive(Debug, thiserror::Error)]
enum PackError {
    #[error("{path}: {source}")]
    Io { path: String, source: std::io::Error },
    #[error("{path}: {source}")]
    Zip { path: String, source: zip::result::ZipError },
    #[error("{0}")]
    Case(String),
}

fn io(path: &Path) -> impl FnOnce(std::io::Error) -> PackError + '_ {
    move |source| PackError::Io {
        path: path.display().to_string(),
        source,
    }
}

fn pack(kind: FmuKind, lib: &[u8], networks: &Path, out: &Path) -> Result<PathBuf, PackError> {
    let t = kind.table();
    let id = t.model_identifier;
    let path = out.join(format!("{id}.fmu"));
    let tmp = out.join(format!("{id}.fmu.tmp"));
    let f = std::fs::File::create(&tmp).map_err(io(&tmp))?;
    let mut z = zip::ZipWriter::new(f);
    let opts = SimpleFileOptions::default()
        .compression_method(zip::CompressionMethod::Deflated)
        .unix_permissions(0o644);
    let mut add = |name: &str, data: &[u8], mode: u32| -> Result<(), PackError> {
        let zerr = |source| PackError::Zip {
            path: name.to_string(),
            source,
        };
        z.start_file(name, opts.unix_permissions(mode)).map_err(zerr)?;
        z.write_all(data).map_err(io(Path::new(name)))
    };
    add("modelDescription.xml", model_description(t).as_bytes(), 0o644)?;
    add(&format!("binaries/linux64/{id}.so"), lib, 0o755)?;
    add("documentation/index.html", documentation_html(t).as_bytes(), 0o644)?;
    if kind == FmuKind::Controller {
        let mut dirs: Vec<PathBuf> = std::fs::read_dir(networks)
            .map_err(io(networks))?
            .filter_map(|e| e.ok().map(|e| e.path()))
            .filter(|p| p.join("road.toml").is_file())
            .collect();
        dirs.sort();
        for d in dirs {
            let name = d.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
            let road = d.join("road.toml");
            let text = std::fs::read(&road).map_err(io(&road))?;
            add(&format!("resources/{name}/road.toml"), &text, 0o644)?;
        }
    } else {
        add("resources/README.txt", b"The vehicle FMU needs no resources.\n", 0o644)?;
    }
    z.finish().map_err(|source| PackError::Zip {
        path: tmp.display().to_string(),
        source,
    })?;
    std::fs::rename(&tmp, &path).map_err(io(&path))?;
    Ok(path)
}

/// The native reference run of the first case in `case`, written as JSON to `out`.
fn native_run(case: &str, out: &str, cooperative: bool) -> Result<(), PackError> {
    let bad = |e: &dyn std::fmt::Display| PackError::Case(format!("{case}: {e}"));
    let cases = ecam_core::scenario::load(Path::new(case)).map_err(|e| bad(&e))?;
    let c = cases.first().ok_or_else(|| bad(&"no case in the file"))?;
    let text = if cooperative {
        serde_json::to_string(&c.run_cooperative().map_err(|e| bad(&e))?)
    } else {
        serde_json::to_string(&c.run().map_err(|e| bad(&e))?)
    }
    .map_err(|e| bad(&e))?;
    ecam_core::output::write_atomic(Path::new(out), text.as_bytes()).map_err(io(Path::new(out)))
}

fn run(args: &[String]) -> Result<(), PackError> {
    let usage = || {
        PackError::Case("usage: ecam-fmu-pack --lib <libecam_fmu.so> --networks <dir> --out <dir> | --markdown | --native-run <case.toml> <out.json> | --native-coop-run <case.toml> <out.json>".into())
    };
    match args.first().map(String::as_str) {
        Some("--markdown") => {
            print!("{}", markdown_tables());
            return Ok(());
        }
        Some(flag @ ("--native-run" | "--native-coop-run")) => {
            let (Some(case), Some(out)) = (args.get(1), args.get(2)) else {
                return Err(usage());
            };
            return native_run(case, out, flag == "--native-coop-run");
        }
        _ => {}
    }
    let get = |flag: &str| args.iter().position(|a| a == flag).and_then(|i| args.get(i + 1)).map(PathBuf::from);
    let (Some(lib), Some(networks), Some(out)) = (get("--lib"), get("--networks"), get("--out")) else {
        return Err(usage());
    };
    let bytes = std::fs::read(&lib).map_err(io(&lib))?;
    std::fs::create_dir_all(&out).map_err(io(&out))?;
    for k in FmuKind::ALL {
        let p = pack(k, &bytes, &networks, &out)?;
        println!("wrote {} (GUID {})", p.display(), k.guid());
    }
    Ok(())
}

fn main() -> ExitCode {
    let args: Vec<String> = std::env::args().skip(1).collect();
    match run(&args) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("ecam-fmu-pack: {e}");
            ExitCode::FAILURE
        }
    }
}
