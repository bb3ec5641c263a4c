//! The machine a measurement ran on, so that every number the bench prints carries it.

/// The processor's model string (`model name` of `/proc/cpuinfo` on Linux x86,
/// `Hardware`/`CPU part` lines elsewhere), or the architecture when there is none.
pub fn cpu_model() -> String {
    let info = std::fs::read_to_string("/proc/cpuinfo").unwrap_or_default();
    let field = |key: &str| {
        info.lines()
            .filter_map(|l| l.split_once(':'))
            .find(|(k, _)| k.trim() == key)
            .map(|(_, v)| v.split_whitespace().collect::<Vec<_>>().join(" "))
            .filter(|v| !v.is_empty())
    };
    field("model name")
        .or_else(|| field("Hardware"))
        .or_else(|| field("Model"))
        .unwrap_or_else(|| format!("unknown {} processor", std::env::consts::ARCH))
}

/// Logical cores the process may use.
pub fn cores() -> usize {
    std::thread::available_parallelism().map_or(1, |n| n.get())
}
