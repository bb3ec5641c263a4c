//! The WGSL programs: the files of `shaders/`, compiled into the library with
//! `include_str!` and concatenated in dependency order (WGSL itself has no includes).
//!
//! Two programs share most files: [`PROGRAM`] (the quadrotor, entry point
//! `advance_batch` in `main.wgsl`) and [`PLANAR_PROGRAM`] (the planar drone, entry point
//! `advance_planar_batch` in `planar_main.wgsl`), which reuses the quadrotor's step
//! constants, metrics, status codes, rotor lag, random generator and trajectory sampling
//! (unused functions are dropped when a pipeline is built). Both entry points sit on
//! `slab.wgsl`: the uniforms `StepUniforms`, the bindings the two programs share
//! ([`layout::SLAB_BINDINGS`](super::layout::SLAB_BINDINGS)), the trajectory-table
//! accessors, the random draws and the metrics' SoA access.
//! A third, [`REDUCE_PROGRAM`], is the sweep's per-gain-set reduction (`reduce.wgsl`,
//! self-contained).

/// Declares a program: a `&[(name, source)]` list of its files and their concatenation.
macro_rules! program {
    ($(#[$files_doc:meta])* $files:ident, $(#[$doc:meta])* $program:ident: $($name:literal),* $(,)?) => {
        $(#[$files_doc])*
        pub const $files: &[(&str, &str)] = &[$(($name, include_str!(concat!("../../shaders/", $name)))),*];

        $(#[$doc])*
        pub const $program: &str = concat!($(include_str!(concat!("../../shaders/", $name)), "\n"),*);
    };
}

program!(
    /// Every file of the quadrotor program, `(file name in shaders/, source)`, in the
    /// order they are concatenated. Each file's first line names the files it requires.
    QUAD_SOURCES,
    /// The whole quadrotor WGSL program: [`QUAD_SOURCES`] concatenated.
    PROGRAM:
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
    "main.wgsl"
);

program!(
    /// Every file of the planar program, in the order they are concatenated: the
    /// quadrotor's files up to `slab.wgsl` (for `StepConstants`, `Metrics`, the status,
    /// integrator and controller codes, `rotor_lag`, the generator, the trajectory
    /// sampling and the shared slab plumbing), then the planar twins.
    PLANAR_SOURCES,
    /// The whole planar WGSL program: [`PLANAR_SOURCES`] concatenated.
    PLANAR_PROGRAM:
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
    "planar_angle.wgsl",
    "planar_model.wgsl",
    "planar_dynamics.wgsl",
    "planar_flatness.wgsl",
    "planar_control.wgsl",
    "planar_step.wgsl",
    "planar_main.wgsl"
);

/// The sweep's reduction program (entry point `reduce_sets`): one file, `reduce.wgsl`,
/// compiled on its own.
pub const REDUCE_PROGRAM: &str = include_str!("../../shaders/reduce.wgsl");

/// Every file of `shaders/` once, `(file name, source)`: the quadrotor program's files,
/// then the planar program's own, each list in concatenation order, then `reduce.wgsl`.
pub const SOURCES: &[(&str, &str)] = &{
    const N: usize = QUAD_SOURCES.len() + PLANAR_SOURCES.len() - SHARED + 1;
    let mut all: [(&str, &str); N] = [("", ""); N];
    let mut k = 0;
    while k < QUAD_SOURCES.len() {
        all[k] = QUAD_SOURCES[k];
        k += 1;
    }
    let mut j = SHARED;
    while j < PLANAR_SOURCES.len() {
        all[k] = PLANAR_SOURCES[j];
        k += 1;
        j += 1;
    }
    all[k] = ("reduce.wgsl", REDUCE_PROGRAM);
    all
};

/// Files at the start of [`PLANAR_SOURCES`] that are the quadrotor program's (all but
/// its entry point `main.wgsl`).
const SHARED: usize = QUAD_SOURCES.len() - 1;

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
    fn the_planar_program_starts_with_the_shared_files() {
        for k in 0..SHARED {
            assert_eq!(QUAD_SOURCES[k].0, PLANAR_SOURCES[k].0);
        }
        assert_eq!(QUAD_SOURCES[SHARED - 1].0, "slab.wgsl");
        assert_eq!(QUAD_SOURCES[SHARED].0, "main.wgsl");
        let names: std::collections::BTreeSet<&str> = SOURCES.iter().map(|s| s.0).collect();
        assert_eq!(names.len(), SOURCES.len(), "a file is listed twice");
    }
}
