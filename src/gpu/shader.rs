//! The WGSL programs: the files of `shaders/`, compiled into the library with
//! `include_str!` and concatenated in dependency order (WGSL itself has no includes).
//!
//! Every vehicle program starts with [`SLAB_SOURCES`]: `slab.wgsl` (the uniforms
//! `StepUniforms`, the bindings every program shares
//! ([`layout::SLAB_BINDINGS`](super::layout::SLAB_BINDINGS)), the trajectory-table
//! accessors, the random draws and the metrics' SoA access) and everything it requires
//! (the step constants, metrics, status codes, rotor lag, random generator and trajectory
//! sampling of `step.wgsl` and the files before it; functions a program does not call
//! are dropped when its pipeline is built). Each vehicle module declares its own program
//! with `vehicle_program!` (crate-internal): those files, then its own, ending in its
//! entry point (the quadrotor's `main.wgsl`, the planar drone's `planar_*.wgsl`), and
//! hands it to the backend as its [`GpuProgram`](super::GpuProgram); adding a vehicle
//! touches only its module. [`REDUCE_PROGRAM`] is the sweep's per-gain-set reduction (`reduce.wgsl`,
//! self-contained).

/// Declares a program: `$files`, a `&[(name, source)]` list of its files in
/// concatenation order, and `$program`, their concatenation (each file followed by a
/// newline).
macro_rules! program {
    ($(#[$files_doc:meta])* $vis:vis $files:ident, $(#[$doc:meta])* $program:ident: $($name:literal),* $(,)?) => {
        $(#[$files_doc])*
        $vis const $files: &[(&str, &str)] =
            &[$(($name, include_str!(concat!(env!("CARGO_MANIFEST_DIR"), "/shaders/", $name)))),*];

        $(#[$doc])*
        $vis const $program: &str =
            concat!($(include_str!(concat!(env!("CARGO_MANIFEST_DIR"), "/shaders/", $name)), "\n"),*);
    };
}
pub(crate) use program;

/// Declares a vehicle's program (as `program!` does: its file list and their
/// concatenation): the files of [`SLAB_SOURCES`], then the vehicle's own files of
/// `shaders/`, in the order given (the entry point last).
macro_rules! vehicle_program {
    ($(#[$files_doc:meta])* $vis:vis $files:ident, $(#[$doc:meta])* $program:ident: $($name:literal),* $(,)?) => {
        $crate::gpu::shader::program!(
            $(#[$files_doc])* $vis $files,
            $(#[$doc])* $program:
            "math.wgsl",
            "rng.wgsl",
            "quat.wgsl",
            "rotor.wgsl",
            "model.wgsl",
            "dynamics.wgsl",
            "flatness.wgsl",
            "cascaded.wgsl",
            "lqr.wgsl",
            "trajectory.wgsl",
            "step.wgsl",
            "slab.wgsl",
            $($name),*
        );
    };
}
pub(crate) use vehicle_program;

vehicle_program!(
    /// The files every vehicle program starts with, `(file name in shaders/, source)`, in
    /// the order they are concatenated: `slab.wgsl` and everything it requires. Each
    /// file's first line names the files it requires.
    pub SLAB_SOURCES,
    /// [`SLAB_SOURCES`] concatenated: what a vehicle's own files are appended to.
    SLAB_PROGRAM:
);

/// The sweep's reduction program (entry point `reduce_sets`): one file, `reduce.wgsl`,
/// compiled on its own.
pub const REDUCE_PROGRAM: &str = include_str!(concat!(env!("CARGO_MANIFEST_DIR"), "/shaders/reduce.wgsl"));

/// The files a WGSL source says it requires on its first line
/// (`// requires: a.wgsl b.wgsl`, or `// requires: (none)`).
pub fn requires(source: &str) -> Vec<&str> {
    source
        .lines()
        .next()
        .and_then(|l| l.trim().strip_prefix("// requires:"))
        .map(|rest| rest.split_whitespace().filter(|w| w.ends_with(".wgsl")).collect())
        .unwrap_or_default()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_shared_files_are_slab_wgsl_and_what_it_requires() {
        let names: Vec<&str> = SLAB_SOURCES.iter().map(|s| s.0).collect();
        assert_eq!(names.last(), Some(&"slab.wgsl"));
        let unique: std::collections::BTreeSet<&str> = names.iter().copied().collect();
        assert_eq!(unique.len(), names.len(), "a file is listed twice: {names:?}");
        // slab.wgsl needs every file before it, and nothing else.
        let mut needed = std::collections::BTreeSet::new();
        let mut todo = vec!["slab.wgsl"];
        while let Some(f) = todo.pop() {
            if needed.insert(f) {
                let (_, src) = SLAB_SOURCES.iter().find(|s| s.0 == f).unwrap_or_else(|| panic!("`{f}` is not shared"));
                todo.extend(requires(src));
            }
        }
        assert_eq!(needed, unique);
        let joined: String = SLAB_SOURCES.iter().map(|(_, s)| format!("{s}\n")).collect();
        assert_eq!(SLAB_PROGRAM, joined);
    }
}
