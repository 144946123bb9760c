//! Embeds every robot model file in `instances/models/` into the binary, so that the
//! registry works from any directory and a new model variant is one YAML file away.

use std::fmt::Write as _;
use std::path::Path;

fn main() {
    let dir = Path::new("instances/models");
    println!("cargo:rerun-if-changed={}", dir.display());
    let mut names: Vec<String> = std::fs::read_dir(dir)
        .expect("instances/models must exist")
        .filter_map(|entry| entry.ok())
        .map(|entry| entry.file_name().to_string_lossy().into_owned())
        .filter(|name| name.ends_with(".yaml"))
        .collect();
    names.sort();
    let mut code =
        String::from("/// (robot type name, model YAML) for every embedded model file.\n");
    code.push_str("pub const EMBEDDED_MODELS: &[(&str, &str)] = &[\n");
    for name in &names {
        println!("cargo:rerun-if-changed={}/{}", dir.display(), name);
        let stem = name.trim_end_matches(".yaml");
        // The path is resolved when the crate compiles, not here: a target dir shared by two
        // checkouts (or a CI cache reused by a clone at another path) then still finds the files.
        writeln!(
            code,
            "    ({stem:?}, include_str!(concat!(env!(\"CARGO_MANIFEST_DIR\"), {:?}))),",
            format!("/instances/models/{name}")
        )
        .expect("writing to a String cannot fail");
    }
    code.push_str("];\n");
    let out = std::env::var("OUT_DIR").expect("cargo sets OUT_DIR");
    std::fs::write(Path::new(&out).join("embedded_models.rs"), code).expect("OUT_DIR is writable");
}
