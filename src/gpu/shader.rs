//! The WGSL program: the files of `shaders/`, compiled into the library with
//! `include_str!` and concatenated in dependency order (WGSL itself has no includes).

macro_rules! shader_files {
    ($($name:literal),* $(,)?) => {
        /// Every file of the WGSL program, `(file name in shaders/, source)`, in the order
        /// they are concatenated. Each file's first line names the files it requires.
        pub const SOURCES: &[(&str, &str)] = &[$(($name, include_str!(concat!("../../shaders/", $name)))),*];

        /// The whole WGSL program: [`SOURCES`] concatenated.
        pub const PROGRAM: &str = concat!($(include_str!(concat!("../../shaders/", $name)), "\n"),*);
    };
}

shader_files!(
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
    "main.wgsl"
);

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
