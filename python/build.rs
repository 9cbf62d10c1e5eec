//! Embeds the committed `models/default.json` so that an installed wheel carries the default
//! model wherever it is installed. The file is produced by `tire train`; a checkout without it
//! still builds, and `Model.default()` then raises `ModelFormatError` saying so.

use std::path::PathBuf;

fn main() {
    println!("cargo::rustc-check-cfg=cfg(tirefriction_default_model)");
    let manifest = PathBuf::from(std::env::var_os("CARGO_MANIFEST_DIR").unwrap_or_default());
    let model = manifest.join("..").join("models").join("default.json");
    println!("cargo::rerun-if-changed={}", model.display());
    if model.is_file() {
        println!("cargo::rustc-cfg=tirefriction_default_model");
        println!(
            "cargo::rustc-env=TIREFRICTION_DEFAULT_MODEL={}",
            model.display()
        );
    }
}
