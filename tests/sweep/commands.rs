//! The `sweep` and `merge` commands end to end.

use crate::common::quadbatch;
use crate::common::sweep::*;
use quadbatch::sweep::SweepSpec;
use std::path::Path;

#[test]
fn sweep_and_merge_commands_end_to_end() {
    let dir = temp_dir("cli");
    let spec_path = dir.join("tiny.toml");
    std::fs::write(
        &spec_path,
        "seed = 3\n[sim]\nduration = 0.5\n[sweep]\nrepetitions = 3\n[sweep.gains.kp_pos]\nmin = 2.0\nmax = 12.0\nsteps = 5\n[sweep.gains.kd_pos]\nvalues = [2.0, 4.0, 6.0]\n[randomize]\nposition = [0.2, 0.2, 0.1]\n[output]\ntop = 4\n",
    )
    .unwrap();
    let p = |d: &Path| d.to_str().unwrap().to_string();
    let (spec_s, whole) = (p(&spec_path), p(&dir.join("whole")));
    let (code, out, err) = quadbatch(&["sweep", &spec_s, "--out", &whole]);
    assert_eq!(code, 0, "{err}");
    assert!(out.contains("rank") && out.contains("kp_pos") && out.contains("drone-steps/s"), "{out}");
    let table_rows = out.lines().filter(|l| l.starts_with(|c: char| c.is_ascii_digit()) && l.contains(" %")).count();
    assert_eq!(table_rows, 4, "top 4 rows:\n{out}");

    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("whole/summary.json")).unwrap()).unwrap();
    assert_eq!(summary["run"]["partial"], false);
    assert_eq!(summary["run"]["gain_sets_done"], 15);
    assert_eq!(summary["run"]["drone_steps"], 15 * 3 * 250);
    assert_eq!(summary["seed"], 3);
    assert_eq!(summary["spec"]["sweep"]["repetitions"], 3);
    assert_eq!(summary["best"].as_array().unwrap().len(), 4);
    assert_eq!(summary["best"][0]["rank"], 1);
    assert!(summary["run"]["drone_steps_per_s"].as_f64().unwrap() > 0.0);
    assert_eq!(summary["quadbatch_version"], env!("CARGO_PKG_VERSION"));

    let csv = std::fs::read_to_string(dir.join("whole/gain_sets.csv")).unwrap();
    let lines: Vec<&str> = csv.lines().collect();
    assert_eq!(lines.len(), 16);
    assert!(lines[0].starts_with("index,kp_pos,kd_pos,drones,crashed,diverged,failure_rate,rms_error_mean"));
    let mut ranks: Vec<u32> = lines[1..].iter().map(|l| l.rsplit(',').next().unwrap().parse().unwrap()).collect();
    ranks.sort();
    assert_eq!(ranks, (1..=15).collect::<Vec<_>>());

    let png = std::fs::File::open(dir.join("whole/heatmap_kp_pos_kd_pos.png")).unwrap();
    let mut reader = png::Decoder::new(std::io::BufReader::new(png)).read_info().unwrap();
    let mut buf = vec![0; reader.output_buffer_size().unwrap()];
    let info = reader.next_frame(&mut buf).unwrap();
    assert!(info.width > 200 && info.height > 200, "{}×{}", info.width, info.height);
    let colours: std::collections::BTreeSet<&[u8]> = buf[..info.buffer_size()].chunks(3).collect();
    assert!(colours.len() > 10, "a heat map has many colours, got {}", colours.len());

    // Two shards and a merge give the same CSV bytes.
    let (s0, s1, merged) = (p(&dir.join("s0")), p(&dir.join("s1")), p(&dir.join("merged")));
    for (shard, d) in [("0/2", &s0), ("1/2", &s1)] {
        let (code, _, err) = quadbatch(&["sweep", &spec_s, "--out", d, "--shard", shard, "--max-batch", "6"]);
        assert_eq!(code, 0, "{err}");
    }
    let (code, out, err) = quadbatch(&["merge", &s0, &s1, "--out", &merged]);
    assert_eq!(code, 0, "{err}");
    assert!(out.contains("rank"), "{out}");
    assert_eq!(std::fs::read_to_string(dir.join("merged/gain_sets.csv")).unwrap(), csv);

    // A bad spec is an error naming the key, not a panic; the built-in spec prints.
    std::fs::write(dir.join("bad.toml"), "[sweep]\nrepetitions = 0\n[sweep.gains.kp_pos]\nvalues = [1.0]\n").unwrap();
    let (code, _, err) = quadbatch(&["sweep", &p(&dir.join("bad.toml")), "--out", &p(&dir.join("never"))]);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("sweep.repetitions") && !err.contains("panicked"), "{err}");
    let (code, _, err) = quadbatch(&["sweep", &spec_s, "--shard", "2/2"]);
    assert_eq!(code, 2, "{err}");
    let (code, out, _) = quadbatch(&["sweep", "--print-spec"]);
    assert_eq!(code, 0);
    assert_eq!(SweepSpec::from_toml(&out, Path::new("printed")).unwrap(), SweepSpec::builtin().unwrap());
    let _ = std::fs::remove_dir_all(&dir);
}
