//! Embeds every preset under `data/presets/` into the crate, so the binary needs no data
//! directory at run time.
use std::{env, fs, path::Path};

fn main() {
    // Read at run time, not with env!(): the compiled build script is reused from a shared
    // target directory by clones at other paths.
    let manifest = env::var("CARGO_MANIFEST_DIR").expect("cargo sets CARGO_MANIFEST_DIR");
    let dir = Path::new(&manifest).join("../../data/presets");
    println!("cargo:rerun-if-changed={}", dir.display());
    let mut names: Vec<_> = fs::read_dir(&dir)
        .unwrap_or_else(|e| panic!("cannot read the presets in {}: {e}", dir.display()))
        .filter_map(|e| e.ok())
        .map(|e| e.path())
        .filter(|p| p.extension().is_some_and(|x| x == "toml"))
        .collect();
    names.sort();
    let mut out = String::from("/// (name, TOML text) of every preset, sorted by name.\npub static PRESETS: &[(&str, &str)] = &[\n");
    for p in &names {
        println!("cargo:rerun-if-changed={}", p.display());
        let stem = p.file_stem().unwrap().to_str().unwrap();
        out.push_str(&format!("    ({stem:?}, include_str!({:?})),\n", p.canonicalize().unwrap().display().to_string()));
    }
    out.push_str("];\n");
    fs::write(Path::new(&env::var("OUT_DIR").unwrap()).join("presets.rs"), out).unwrap();
}
