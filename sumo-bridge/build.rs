//! Link with an rpath to the directory of the libpython that pyo3 was configured against, so
//! the binaries (and test binaries) load exactly that library and never another Python's.
fn main() {
    let cfg = pyo3_build_config::get();
    if let Some(dir) = cfg.lib_dir() {
        println!("cargo:rustc-link-arg=-Wl,-rpath,{dir}");
    }
    println!("cargo:rustc-env=ECAM_SUMO_LIBPYTHON_DIR={}", cfg.lib_dir().unwrap_or_default());
    println!("cargo:rerun-if-env-changed=PYO3_PYTHON");
    println!("cargo:rerun-if-changed=build.rs");
}
