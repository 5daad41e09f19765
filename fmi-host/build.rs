//! Builds the C logger of the FMI importer (`src/logger_shim.c`): the FMI logger is C-variadic, which Rust
//! can declare and pass on but not define.

fn main() {
    println!("cargo:rerun-if-changed=src/logger_shim.c");
    cc::Build::new()
        .file("src/logger_shim.c")
        .warnings(true)
        .extra_warnings(true)
        .warnings_into_errors(true)
        .compile("tspvc_fmi2_logger_shim");
}
