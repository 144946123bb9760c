//! Embeds every robot model file in `instances/models/` and every planner config in
//! `configs/planner/` into the binary, so that the registry and the planner defaults work from any
//! directory and a new model variant is one YAML file (plus its planner TOML) away.

use std::fmt::Write as _;
use std::path::Path;

/// Writes `pub const NAME: &[(&str, &str)]` with (file stem, contents) of every `ext` file in
/// `dir`, sorted by name.
fn embed(code: &mut String, name: &str, dir: &str, ext: &str, doc: &str) {
    println!("cargo:rerun-if-changed={dir}");
    let mut files: Vec<String> = std::fs::read_dir(dir)
        .unwrap_or_else(|e| panic!("{dir} must exist: {e}"))
        .filter_map(|entry| entry.ok())
        .map(|entry| entry.file_name().to_string_lossy().into_owned())
        .filter(|file| file.ends_with(ext))
        .collect();
    files.sort();
    writeln!(code, "/// {doc}").expect("writing to a String cannot fail");
    writeln!(code, "pub const {name}: &[(&str, &str)] = &[")
        .expect("writing to a String cannot fail");
    for file in &files {
        println!("cargo:rerun-if-changed={dir}/{file}");
        let stem = file.trim_end_matches(ext);
        // The path is resolved when the crate compiles, not here: a target dir shared by two
        // checkouts (or a CI cache reused by a clone at another path) then still finds the files.
        writeln!(
            code,
            "    ({stem:?}, include_str!(concat!(env!(\"CARGO_MANIFEST_DIR\"), {:?}))),",
            format!("/{dir}/{file}")
        )
        .expect("writing to a String cannot fail");
    }
    code.push_str("];\n");
}

fn main() {
    let out = std::env::var("OUT_DIR").expect("cargo sets OUT_DIR");
    let mut models = String::new();
    embed(
        &mut models,
        "EMBEDDED_MODELS",
        "instances/models",
        ".yaml",
        "(robot type name, model YAML) for every embedded model file.",
    );
    std::fs::write(Path::new(&out).join("embedded_models.rs"), models)
        .expect("OUT_DIR is writable");
    let mut planner = String::new();
    embed(
        &mut planner,
        "EMBEDDED_PLANNER_CONFIGS",
        "configs/planner",
        ".toml",
        "(robot type name, planner config TOML) for every embedded planner config.",
    );
    std::fs::write(Path::new(&out).join("embedded_planner_configs.rs"), planner)
        .expect("OUT_DIR is writable");
}
