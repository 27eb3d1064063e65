//! End-to-end tests of the `isac` command, as a user runs it.

#![allow(clippy::unwrap_used, clippy::expect_used)] // tests fail by panicking

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn isac(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_isac")).args(args).output().expect("the isac binary runs")
}

fn temp_dir(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("isac-cli-test-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

fn read(dir: &Path, file: &str) -> String {
    std::fs::read_to_string(dir.join(file)).unwrap_or_else(|e| panic!("{file}: {e}"))
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

mod reproduce {
    use super::*;

    #[test]
    fn every_figure_at_a_few_hundred_trials() {
        let dir = temp_dir("all");
        let out =
            isac(&["reproduce", "all", "--trials", "200", "--seed", "5", "--out", dir.to_str().unwrap()]);
        assert!(out.status.success(), "{}", stderr(&out));
        for stem in ["fig3", "fig4a", "fig4b", "fig5a", "fig5b"] {
            let csv = read(&dir, &format!("{stem}.csv"));
            let rows = csv.lines().count() - 1;
            let expected = match stem {
                "fig3" => 10 * 5,      // J_max × methods
                "fig4a" => 2 * 7,      // fading × M
                "fig4b" => 2 * 4 * 10, // fading × M × iterations
                "fig5a" => 2 * 6,      // AWGN only: K × T_L
                _ => 3 * 2 * 6,        // fading × K × T_L
            };
            assert_eq!(rows, expected, "{stem}.csv");
            assert!(!csv.contains("NaN") && !csv.contains("inf"), "{stem}.csv has non-finite numbers");
            let json: serde_json::Value = serde_json::from_str(&read(&dir, &format!("{stem}.json"))).unwrap();
            assert_eq!(json["seed"], 5);
            assert_eq!(json["trials_per_point"], 200);
            assert_eq!(json["version"], env!("CARGO_PKG_VERSION"));
            assert!(json["elapsed_s"].as_f64().unwrap() > 0.0);
            assert!(json["base_scenario"]["radio"]["wavelength_m"].as_f64() == Some(0.03));
            let svg = read(&dir, &format!("{stem}.svg"));
            assert!(svg.starts_with("<svg") && svg.trim_end().ends_with("</svg>"), "{stem}.svg");
            assert!(svg.contains("<text"), "{stem}.svg has no text");
            let png = std::fs::read(dir.join(format!("{stem}.png"))).unwrap();
            assert_eq!(&png[1..4], b"PNG");
        }
        let report = read(&dir, "report.md");
        assert!(report.contains("| Claim | Point | Paper |"));
        assert!(report.contains("M = 64: 1.2 m (Rayleigh)"));
        assert!(report.contains("throughput loss at T_L = 0 ms: 2.8 % (K = 3)"));
        assert!(report.contains("2.830 %"), "K = 3 loss at T_L = 0 is 2.83 %");
        assert!(report.contains("0.377 %"), "K = 4 loss at T_L = 5 is 0.377 %");
    }

    /// `reproduce beyond` at a few trials: every figure, the ToA outliers in the tables, the
    /// "Reaching 10 cm" and the paired-fusion tables in the report, the pilot layouts in the
    /// sidecars, and the same numbers with 1 and 2 threads.
    #[test]
    fn the_study_beyond_the_paper_at_a_few_trials() {
        let dirs: Vec<PathBuf> = ["1", "2"].iter().map(|t| temp_dir(&format!("beyond-{t}"))).collect();
        for (dir, threads) in dirs.iter().zip(["1", "2"]) {
            let out = isac(&[
                "reproduce",
                "beyond",
                "--trials",
                "16",
                "--threads",
                threads,
                "--out",
                dir.to_str().unwrap(),
            ]);
            assert!(out.status.success(), "{}", stderr(&out));
        }
        let dir = &dirs[0];
        let stems = [
            "beyond_m_awgn",
            "beyond_m_awgn_median",
            "beyond_m_rician",
            "beyond_m_rician_median",
            "beyond_m_rayleigh",
            "beyond_m_rayleigh_median",
            "beyond_jmax_rician",
            "beyond_jmax_rician_median",
            "beyond_tdl",
            "beyond_tdl_median",
        ];
        for stem in stems {
            let csv = read(dir, &format!("{stem}.csv"));
            assert_eq!(csv, read(&dirs[1], &format!("{stem}.csv")), "{stem}.csv: threads changed a number");
            assert!(csv.lines().next().unwrap().ends_with(",toa_outliers"), "{stem}.csv");
            let rows = csv.lines().count() - 1;
            let expected = match stem {
                "beyond_tdl" | "beyond_tdl_median" => 2 * 2 * 3, // profile × estimator × DS at J_max = 10
                s if s.starts_with("beyond_jmax") => 5 * 10,     // series × J_max
                _ => 7 * 5,                                      // M × series
            };
            assert_eq!(rows, expected, "{stem}.csv");
            assert!(read(dir, &format!("{stem}.svg")).contains("10 cm target"), "{stem}.svg");
        }
        // the angles (3 channels × 3 K) and the selection baselines (3 channels)
        for fading in ["awgn", "rician", "rayleigh"] {
            for k in 1..=3 {
                let stem = format!("beyond_aoa_{fading}_k{k}");
                let csv = read(dir, &format!("{stem}.csv"));
                assert_eq!(
                    csv,
                    read(&dirs[1], &format!("{stem}.csv")),
                    "{stem}.csv: threads changed a number"
                );
                let header = csv.lines().next().unwrap();
                assert!(
                    header.ends_with(",toa_outliers,ambiguous_final,ambiguous_estimates"),
                    "{stem}.csv: {header}"
                );
                assert_eq!(csv.lines().count() - 1, 5 * 5, "{stem}.csv: M × series");
            }
            let stem = format!("beyond_select_{fading}");
            let csv = read(dir, &format!("{stem}.csv"));
            assert_eq!(csv, read(&dirs[1], &format!("{stem}.csv")), "{stem}.csv: threads changed a number");
            assert_eq!(csv.lines().count() - 1, 5 * 3 * 10, "{stem}.csv: series × selector × J_max");
        }
        let sidecar: serde_json::Value = serde_json::from_str(&read(dir, "beyond_m_awgn.json")).unwrap();
        let pilots = &sidecar["points"][0]["pilots"][0];
        assert_eq!(pilots["subcarriers"], 12, "{pilots}");
        let report = read(dir, "report.md");
        for needle in [
            "### Reaching 10 cm",
            "### Reaching 10 cm under multipath",
            "fuse all** against",
            "| Rayleigh | ToA comb (L = 1) |",
            "### Reaching 10 cm with angles",
            "| Rician | ToA + AoA UCA | K = 1 |",
            "**greedy** against **branch_and_bound**",
            "**nearest** against **branch_and_bound** (`iterations_mean`)",
        ] {
            assert!(report.contains(needle), "report.md lacks `{needle}`");
        }
    }

    /// Runs `reproduce <target> --trials <trials> --<flag> <value>` for each value, asserts that
    /// every run succeeds and that each of `stems`' CSV files is the same in all of them, and
    /// returns the output directories.
    fn same_csvs_for_each(
        target: &str,
        trials: &str,
        flag: &str,
        values: &[&str],
        stems: &[&str],
    ) -> Vec<PathBuf> {
        let dirs: Vec<PathBuf> = values.iter().map(|v| temp_dir(&format!("{flag}-{v}"))).collect();
        for (dir, value) in dirs.iter().zip(values) {
            let flag = format!("--{flag}");
            let out = isac(&[
                "reproduce",
                target,
                "--trials",
                trials,
                &flag,
                value,
                "--out",
                dir.to_str().unwrap(),
            ]);
            assert!(out.status.success(), "{}", stderr(&out));
        }
        for stem in stems {
            let first = read(&dirs[0], &format!("{stem}.csv"));
            for (dir, value) in dirs.iter().zip(values).skip(1) {
                assert_eq!(first, read(dir, &format!("{stem}.csv")), "{stem}.csv with --{flag} {value}");
            }
        }
        dirs
    }

    #[test]
    fn thread_count_does_not_change_any_number() {
        let figures = ["fig3", "fig4a", "fig4b", "fig5a", "fig5b"];
        same_csvs_for_each("all", "120", "threads", &["1", "2", "4"], &figures);
    }

    /// `--registers` caps the vector registers (`isac::simd`): the same numbers, and the JSON
    /// sidecar records which ran.
    #[test]
    fn register_width_does_not_change_any_number() {
        let dirs =
            same_csvs_for_each("fig4a", "150", "registers", &["baseline", "avx2", "avx512"], &["fig4a"]);
        assert!(read(&dirs[0], "fig4a.json").contains("\"registers\": \"baseline\""));
        let out = isac(&["reproduce", "fig4a", "--registers", "avx1024"]);
        assert_eq!(out.status.code(), Some(2), "{}", stderr(&out));
    }

    /// `reproduce all` computes Fig. 5's K = 3 groups with Fig. 3's and Fig. 4's; every
    /// figure is byte for byte what its own run gives.
    #[test]
    fn shared_groups_give_the_figures_of_separate_runs() {
        let all = temp_dir("shared-all");
        let out = isac(&["reproduce", "all", "--trials", "160", "--out", all.to_str().unwrap()]);
        assert!(out.status.success(), "{}", stderr(&out));
        let says = String::from_utf8_lossy(&out.stdout).to_string();
        assert!(says.contains("fig5: 36 points x 160 trials in"), "{says}");
        assert!(says.contains("(3 of 6 groups computed with an earlier experiment's)"), "{says}");
        for figure in ["fig3", "fig4a", "fig4b", "fig5a", "fig5b"] {
            let alone = temp_dir(&format!("shared-{figure}"));
            let out = isac(&["reproduce", figure, "--trials", "160", "--out", alone.to_str().unwrap()]);
            assert!(out.status.success(), "{}", stderr(&out));
            assert!(!String::from_utf8_lossy(&out.stdout).contains("earlier experiment"));
            let csv = format!("{figure}.csv");
            assert_eq!(read(&all, &csv), read(&alone, &csv), "{csv}");
        }
    }

    /// Every number in every output file is finite (JSON writes non-finite floats as null,
    /// so nulls are allowed only where a parameter is optional).
    #[test]
    fn no_output_file_holds_a_non_finite_number() {
        let dir = temp_dir("finite");
        let out = isac(&["reproduce", "all", "--trials", "150", "--out", dir.to_str().unwrap()]);
        assert!(out.status.success(), "{}", stderr(&out));
        fn nulls_ok(v: &serde_json::Value, key: &str) -> bool {
            match v {
                serde_json::Value::Null => [
                    "budget_ms",
                    "j_max",
                    "numerology",
                    "music_subband",
                    "music_decimation",
                    "max_range_m",
                    "clutter_density",
                    "clutter_size_m",
                    "clutter_height_m",
                    "machine_size_m",
                    "ap_height_m",
                    "target_height_m",
                    "robust_tuning",
                    "los_ratio_min",
                    "epoch_ms",
                    "values",
                    "range",
                    "plot",
                    "label",
                    "x",
                ]
                .contains(&key),
                serde_json::Value::Number(n) => n.as_f64().is_some_and(f64::is_finite),
                serde_json::Value::Array(a) => a.iter().all(|x| nulls_ok(x, key)),
                serde_json::Value::Object(o) => o.iter().all(|(k, x)| nulls_ok(x, k)),
                _ => true,
            }
        }
        let mut files = 0;
        for entry in std::fs::read_dir(&dir).unwrap() {
            let path = entry.unwrap().path();
            let ext = path.extension().and_then(|e| e.to_str()).unwrap_or_default().to_string();
            if !["csv", "json", "md", "svg"].contains(&ext.as_str()) {
                continue;
            }
            files += 1;
            let text = std::fs::read_to_string(&path).unwrap();
            // words are split at what is not a letter, digit or `_` (so that a key such as
            // `inf_los` is one word, not a non-finite number)
            let bad = text
                .split(|c: char| !(c.is_ascii_alphanumeric() || c == '_'))
                .find(|t| ["nan", "inf", "infinity"].contains(&t.to_ascii_lowercase().as_str()));
            assert_eq!(bad, None, "{} contains `{}`", path.display(), bad.unwrap_or_default());
            if ext == "json" {
                let v: serde_json::Value = serde_json::from_str(&text).unwrap();
                assert!(nulls_ok(&v, ""), "{} has a null number", path.display());
            }
        }
        assert!(files >= 16, "{files} files scanned");
    }

    #[test]
    fn single_panels_write_only_their_files() {
        let dir = temp_dir("fig4b");
        let out = isac(&["reproduce", "fig4b", "--trials", "100", "--out", dir.to_str().unwrap()]);
        assert!(out.status.success(), "{}", stderr(&out));
        assert!(dir.join("fig4b.csv").exists() && !dir.join("fig4a.csv").exists());
        let csv = read(&dir, "fig4b.csv");
        assert!(csv.starts_with(
            "point,channel.fading,channel.antennas,j_max,method,trials,iterations,converged,cdf"
        ));
    }
}

mod bad_input {
    use super::*;

    fn run_file(name: &str, body: &str) -> Output {
        let dir = temp_dir(name);
        let file = dir.join("exp.toml");
        std::fs::write(&file, format!("[experiment]\nname = \"t\"\ntrials = 10\n{body}")).unwrap();
        isac(&["run", file.to_str().unwrap(), "--out", dir.to_str().unwrap()])
    }

    fn assert_rejected(out: &Output, needle: &str) {
        assert_eq!(out.status.code(), Some(2), "{}", stderr(out));
        assert!(stderr(out).contains(needle), "`{needle}` not in: {}", stderr(out));
        assert!(!stderr(out).contains("panicked"));
    }

    #[test]
    fn invalid_parameters_name_themselves() {
        assert_rejected(&run_file("k2", "[scenario]\nselection.k = 2"), "selection.k");
        assert_rejected(&run_file("k41", "[scenario]\nselection.k = 41"), "selection.k");
        assert_rejected(&run_file("m0", "[scenario]\nchannel.antennas = 0"), "channel.antennas");
        assert_rejected(&run_file("j0", "[scenario]\nframe.j_max = 0"), "frame.j_max");
        assert_rejected(&run_file("lambda", "[scenario]\nradio.wavelength_m = -0.03"), "radio.wavelength_m");
        assert_rejected(&run_file("inf", "[scenario]\nradio.tx_power_dbm = inf"), "radio.tx_power_dbm");
        assert_rejected(
            &run_file("nan", "[scenario]\ndeployment.area_width_m = nan"),
            "deployment.area_width_m",
        );
        assert_rejected(&run_file("tl", "[scenario]\nframe.feedback_ms = 12.0"), "J_max = 0");
        assert_rejected(&run_file("key", "[scenario]\nchannel.antenas = 4"), "antenas");
        assert_rejected(
            &run_file("sweep", "[[sweep]]\nparameter = \"selection.k\"\nvalues = [3, 50]"),
            "selection.k",
        );
    }

    /// The parameters of docs/beyond.md: pilots, multipath, ToA and fusion; each bad value exits 2
    /// naming its parameter (with a did-you-mean for near misses).
    #[test]
    fn invalid_beyond_parameters_name_themselves() {
        let comb = "[scenario]\nsensing.ranging = \"toa\"\nsensing.pilots = \"comb\"\n";
        // a comb that does not fit the carrier: 10 RBs of REs on one symbol = 1680 subcarriers
        assert_rejected(
            &run_file("comb-fit", &format!("{comb}[[method]]\npreset = \"proposed\"\nrbs_per_ap = 10")),
            "sensing.comb_symbols",
        );
        // L must divide the 168 REs of an RB
        assert_rejected(
            &run_file("comb-l", &format!("{comb}sensing.comb_symbols = 5")),
            "sensing.comb_symbols",
        );
        assert_rejected(
            &run_file("comb-l15", &format!("{comb}sensing.comb_symbols = 15")),
            "sensing.comb_symbols",
        );
        // K APs that do not fit disjointly: L = 14 on 12 subcarriers has 106 offsets, K = 107 no
        assert_rejected(
            &run_file(
                "comb-k",
                &format!("{comb}sensing.comb_symbols = 14\ndeployment.n_aps = 200\nselection.k = 107"),
            ),
            "sensing.comb_symbols",
        );
        // angles (docs/angles.md): K = 1 without angles, a UCA of 2 elements, an unknown array,
        // one antenna with angles
        assert_rejected(&run_file("k1", "[scenario]\nselection.k = 1"), "selection.k");
        assert_rejected(
            &run_file("k2-toa", "[scenario]\nselection.k = 2\nsensing.ranging = \"toa\""),
            "selection.k",
        );
        assert_rejected(
            &run_file(
                "uca2",
                "[scenario]\ndeployment.array = \"uca\"\nchannel.antennas = 2\nsensing.ranging = \"rss_aoa\"",
            ),
            "deployment.array",
        );
        assert_rejected(&run_file("array-x", "[scenario]\ndeployment.array = \"upa\""), "deployment.array");
        assert_rejected(
            &run_file("m1-aoa", "[scenario]\nsensing.ranging = \"toa_aoa\"\nselection.k = 1"),
            "channel.antennas",
        );
        assert_rejected(
            &run_file("sel-x", "[scenario]\nselection.selector = \"random\""),
            "selection.selector",
        );
        let tdl = "[scenario]\nchannel.fading = \"tdl\"\n";
        assert_rejected(
            &run_file("ds-neg", &format!("{tdl}channel.delay_spread_ns = -30.0")),
            "channel.delay_spread_ns",
        );
        assert_rejected(
            &run_file("ds-nan", &format!("{tdl}channel.delay_spread_ns = nan")),
            "channel.delay_spread_ns",
        );
        assert_rejected(
            &run_file("ds-inf", &format!("{tdl}channel.delay_spread_ns = inf")),
            "channel.delay_spread_ns",
        );
        assert_rejected(&run_file("tdl-f", &format!("{tdl}channel.tdl_profile = \"F\"")), "tdl_profile");
        // taps that outrun the unambiguous delay: TDL-E reaches 20.65 DS = 2065 ns at 100 ns,
        // beyond the 629 ns of a comb with L = 14 (spacing 106)
        assert_rejected(
            &run_file(
                "taps",
                &format!(
                    "{tdl}channel.tdl_profile = \"E\"\nchannel.delay_spread_ns = 100.0\nsensing.ranging = \"toa\"\n\
                     sensing.pilots = \"comb\"\nsensing.comb_symbols = 14"
                ),
            ),
            "channel.delay_spread_ns",
        );
        // fading statistics the edge server cannot know under multipath
        assert_rejected(
            &run_file("fa-tdl", &format!("{tdl}estimator.weights = \"fading_aware\"")),
            "estimator.weights",
        );
        assert_rejected(
            &run_file("bias-tdl", &format!("{tdl}sensing.bias_correction = \"fading_mean\"")),
            "sensing.bias_correction",
        );
        // near misses
        let out = run_file("tof", "[scenario]\nsensing.ranging = \"tof\"");
        assert_rejected(&out, "did you mean `toa`?");
        assert_rejected(&run_file("fuse", "[scenario]\nestimator.fuse = \"every\""), "estimator.fuse");
        assert_rejected(
            &run_file("pilot", "[scenario]\nsensing.pilot = \"comb\""),
            "did you mean `sensing.pilots`?",
        );
        assert_rejected(
            &run_file("thr", "[scenario]\nsensing.first_path_threshold_db = -3.0"),
            "sensing.first_path_threshold_db",
        );
        assert_rejected(
            &run_file("os", "[scenario]\nsensing.toa_oversampling = 0"),
            "sensing.toa_oversampling",
        );
        // the first-path estimators and the numerology (docs/multipath.md)
        let music = "[scenario]\nsensing.ranging = \"toa\"\nsensing.pilots = \"comb\"\nsensing.toa_estimator = \"music\"\n";
        let window = "sensing.toa_estimator = \"windowed_first_path\"\nsensing.toa_window = \"hamming\"";
        assert_rejected(&run_file("win", &format!("[scenario]\n{window}")), "sensing.toa_window");
        assert_rejected(
            &run_file("win2", "[scenario]\nsensing.toa_window = \"han\""),
            "did you mean `hann`?",
        );
        assert_rejected(
            &run_file("sub-long", &format!("{music}sensing.music_subband = 169")),
            "sensing.music_subband",
        );
        assert_rejected(
            &run_file("sub-short", &format!("{music}sensing.music_subband = 6\nsensing.music_order = 6")),
            "sensing.music_subband",
        );
        assert_rejected(
            &run_file(
                "order",
                &format!(
                    "{music}sensing.music_decimation = 1\nsensing.music_subband = 160\nsensing.music_order = 10"
                ),
            ),
            "sensing.music_order",
        );
        // the sub-band is checked against the RBs the method senses with: at 400 MHz 224 of the
        // 336 subcarriers of 2 RBs per AP runs, 337 is refused (and 224 with 1 RB, 168)
        let wide = |p: u32, rbs: u32| {
            format!(
                "{music}radio.numerology = 3\nchannel.fading = \"tdl\"\nchannel.delay_spread_ns = 30.0\n\
                 sensing.music_subband = {p}\n[[method]]\npreset = \"proposed\"\nrbs_per_ap = {rbs}\n"
            )
        };
        let ok = run_file("sub-wide", &wide(224, 2));
        assert_eq!(ok.status.code(), Some(0), "{}", stderr(&ok));
        let out = run_file("sub-wide-long", &wide(337, 2));
        assert_rejected(&out, "sensing.music_subband");
        assert_rejected(&out, "2 RB(s) per AP");
        assert_rejected(&run_file("sub-wide-1", &wide(224, 1)), "sensing.music_subband");
        // ESPRIT needs its paths within the P − 1 shifted rows of the sub-band
        let esprit = music.replace("\"music\"", "\"esprit\"");
        assert_rejected(
            &run_file(
                "esprit-order",
                &format!("{esprit}sensing.music_subband = 12\nsensing.music_order = 12"),
            ),
            "sensing.music_order",
        );
        assert_rejected(&run_file("order-rule", &format!("{music}sensing.music_order = \"bic\"")), "mdl");
        assert_rejected(
            &run_file("dec", &format!("{music}sensing.music_decimation = 100")),
            "sensing.music_decimation",
        );
        assert_rejected(
            &run_file("fa", "[scenario]\nsensing.first_path_false_alarm = 1.5"),
            "sensing.first_path_false_alarm",
        );
        assert_rejected(&run_file("mu", "[scenario]\nradio.numerology = 4"), "radio.numerology");
        assert_rejected(&run_file("nrb", "[scenario]\nradio.numerology = 1\nframe.n_rb = 274"), "frame.n_rb");
        assert_rejected(&run_file("nrb0", "[scenario]\nframe.n_rb = 107"), "frame.n_rb");
        assert_rejected(
            &run_file("bw", "[scenario]\nradio.numerology = 3\nradio.bandwidth_hz = 20e6"),
            "radio.bandwidth_hz",
        );
        assert_rejected(
            &run_file("slot", "[scenario]\nradio.numerology = 0\nframe.sensing_ms = 0.5"),
            "frame.sensing_ms",
        );
        assert_rejected(
            &run_file("scs", "[scenario]\nradio.numerology = 1\nradio.subcarrier_spacing_hz = 15e3"),
            "radio.subcarrier_spacing_hz",
        );
    }

    /// A hall with machines (docs/hall.md): each bad plan or option exits 2 naming its parameter.
    #[test]
    fn invalid_hall_parameters_name_themselves() {
        let hall = "[scenario]\nchannel.fading = \"inf\"\ndeployment.area_width_m = 120.0\n\
                    deployment.area_height_m = 60.0\nsensing.ranging = \"toa\"\nsensing.pilots = \"comb\"\n";
        let plan =
            |rows: &str| format!("{hall}channel.hall_layout = \"plan\"\nchannel.machines = [{rows}]\n");
        // a box outside the hall, above the ceiling, of no size
        assert_rejected(&run_file("box-out", &plan("[110.0, 10.0, 130.0, 20.0, 3.0]")), "channel.machines");
        assert_rejected(&run_file("box-high", &plan("[10.0, 10.0, 20.0, 20.0, 12.0]")), "above the ceiling");
        assert_rejected(&run_file("box-flat", &plan("[10.0, 10.0, 10.0, 20.0, 3.0]")), "channel.machines");
        // a hall with no free floor left
        assert_rejected(&run_file("box-all", &plan("[0.0, 0.0, 120.0, 60.0, 3.0]")), "no free floor");
        // APs on machines that reach above their antennas
        assert_rejected(
            &run_file(
                "ap-on",
                &format!("{hall}channel.hall_layout = \"drawn\"\ndeployment.ap_placement = \"machines\""),
            ),
            "deployment.ap_placement",
        );
        // map-aware options without a hall with machines
        assert_rejected(
            &run_file("map-sel", &format!("{hall}selection.los_aware = \"map\"")),
            "selection.los_aware",
        );
        assert_rejected(
            &run_file("map-nlos", &format!("{hall}selection.k = 4\nestimator.nlos = \"map\"")),
            "estimator.nlos",
        );
        assert_rejected(
            &run_file("map-first", &format!("{hall}selection.first = \"coverage\"")),
            "selection.first",
        );
        assert_rejected(
            &run_file("map-bad", &format!("{hall}selection.los_aware = \"atlas\"")),
            "selection.los_aware",
        );
        // a layout outside a factory, forced states with machines, a plan file that is not there
        assert_rejected(
            &run_file("flat", "[scenario]\nchannel.hall_layout = \"drawn\""),
            "channel.hall_layout",
        );
        assert_rejected(
            &run_file("forced", &format!("{hall}channel.hall_layout = \"drawn\"\nchannel.inf_los = \"los\"")),
            "channel.inf_los",
        );
        assert_rejected(
            &run_file("file", &format!("{hall}channel.hall_plan = \"/nonexistent/plan.csv\"")),
            "channel.hall_plan",
        );
    }

    /// The parameters of a track (docs/tracking.md): each bad value exits 2 naming it.
    #[test]
    fn invalid_track_parameters_name_themselves() {
        let cv = "[scenario]\ntarget.motion = \"constant_velocity\"\ntrack.epochs = 5\n";
        assert_rejected(&run_file("speed", &format!("{cv}target.speed_mps = -1.0")), "target.speed_mps");
        assert_rejected(&run_file("psd", &format!("{cv}target.accel_psd = -0.1")), "target.accel_psd");
        assert_rejected(&run_file("route", "[scenario]\ntarget.motion = \"waypoints\""), "target.waypoints");
        assert_rejected(
            &run_file(
                "route-out",
                "[scenario]\ntarget.motion = \"waypoints\"\ntarget.waypoints = [[10.0, 10.0], [10.0, 500.0]]",
            ),
            "target.waypoints",
        );
        assert_rejected(&run_file("motion", "[scenario]\ntarget.motion = \"teleport\""), "target.motion");
        assert_rejected(&run_file("epochs", "[scenario]\ntrack.epochs = 0"), "track.epochs");
        assert_rejected(
            &run_file("burn", "[scenario]\ntrack.epochs = 5\ntrack.burn_in = 5"),
            "track.burn_in",
        );
        // J_max = 10 occasions of 1 ms do not fit an epoch of 5 ms
        assert_rejected(
            &run_file("epoch", &format!("{cv}frame.j_max = 10\ntrack.epoch_ms = 5.0")),
            "track.epoch_ms",
        );
        assert_rejected(
            &run_file("loss", &format!("{cv}track.loss_threshold_m = 0.0")),
            "track.loss_threshold_m",
        );
        assert_rejected(
            &run_file("tracker", "[scenario]\nestimator.tracker = \"particle\""),
            "estimator.tracker",
        );
        assert_rejected(
            &run_file(
                "ekf-nlos",
                "[scenario]\nestimator.tracker = \"ekf\"\nselection.k = 4\nestimator.nlos = \"huber\"",
            ),
            "estimator.nlos",
        );
        assert_rejected(
            &run_file("gate", "[scenario]\nestimator.tracker_gate = 1.5"),
            "estimator.tracker_gate",
        );
        // K < 3 ranges need the EKF
        assert_rejected(
            &run_file("k2-kalman", "[scenario]\nestimator.tracker = \"kalman\"\nselection.k = 2"),
            "selection.k",
        );
        let ok =
            run_file("k2-ekf", "[scenario]\nestimator.tracker = \"ekf\"\nselection.k = 2\ntrack.epochs = 5");
        assert!(ok.status.success(), "{}", stderr(&ok));
    }

    /// A sweep of named variants is checked like any sweep.
    #[test]
    fn invalid_variants_are_rejected() {
        let sweep = |variants: &str| format!("[[sweep]]\nparameter = \"series\"\nvariants = [{variants}]");
        assert_rejected(
            &run_file("v-key", &sweep("{ label = \"a\", set = { \"sensing.rangin\" = \"toa\" } }")),
            "did you mean `sensing.ranging`?",
        );
        assert_rejected(
            &run_file("v-dup", &sweep("{ label = \"a\" }, { label = \"a\" }")),
            "two variants are labelled",
        );
        assert_rejected(
            &run_file(
                "v-val",
                &sweep(
                    "{ label = \"a\", set = { \"sensing.comb_symbols\" = 5, \"sensing.pilots\" = \"comb\" } }",
                ),
            ),
            "sensing.comb_symbols",
        );
        let dotted = "[[sweep]]\nparameter = \"sensing.ranging\"\nvariants = [{ label = \"a\" }]";
        assert_rejected(&run_file("v-dot", dotted), "without a dot");
        let both = format!(
            "{}\n[[sweep]]\nparameter = \"sensing.ranging\"\nvalues = [\"rss\"]",
            sweep("{ label = \"a\", set = { \"sensing.ranging\" = \"toa\" } }")
        );
        assert_rejected(&run_file("v-both", &both), "also swept");
    }

    /// A legal but questionable layout is run, with a warning naming it: the unambiguous range
    /// of a comb with L = 14 (94 m) is shorter than the area's diagonal (283 m).
    #[test]
    fn a_short_unambiguous_range_is_a_warning() {
        let out = run_file(
            "warn",
            "[scenario]\nsensing.ranging = \"toa\"\nsensing.pilots = \"comb\"\nsensing.comb_symbols = 14\nframe.j_max = 2",
        );
        assert!(out.status.success(), "{}", stderr(&out));
        assert!(
            stderr(&out).contains("warning: t: sensing.pilots: the unambiguous range"),
            "{}",
            stderr(&out)
        );
        assert!(stderr(&out).contains("94.3 m"), "{}", stderr(&out));
    }

    #[test]
    fn bad_arguments_are_usage_errors() {
        let dir = temp_dir("args");
        let out = isac(&["reproduce", "fig3", "--trials", "0", "--out", dir.to_str().unwrap()]);
        assert_rejected(&out, "--trials");
        // a size the machine cannot hold is refused up front, naming the count (not an abort):
        // every trial's values kept up to 10^13 trials (streaming statistics need no check)
        let file = dir.join("huge.toml");
        std::fs::write(&file, "[experiment]\nname = \"huge\"\nexact_trials = 10000000000000\n").unwrap();
        let out = isac(&[
            "run",
            file.to_str().unwrap(),
            "--trials",
            "1000000000000",
            "--out",
            dir.to_str().unwrap(),
        ]);
        assert_rejected(&out, "invalid argument `trials` (--trials) = 1000000000000");
        assert!(stderr(&out).contains("trials per point fit"), "{}", stderr(&out));
        assert!(!dir.join("huge.csv").exists(), "nothing was written");
        let out = isac(&["run", file.to_str().unwrap(), "--trials", "10", "--out", dir.to_str().unwrap()]);
        assert!(out.status.success(), "{}", stderr(&out));
        // the sketch's accuracy is checked before any work
        std::fs::write(&file, "[experiment]\nname = \"huge\"\nsketch_accuracy = 0.7\n").unwrap();
        assert_rejected(&isac(&["run", file.to_str().unwrap()]), "experiment.sketch_accuracy");
        let out = isac(&["run", "/nonexistent/exp.toml"]);
        assert_rejected(&out, "/nonexistent/exp.toml");
        let out = isac(&["reproduce", "fig9"]);
        assert_eq!(out.status.code(), Some(2));
    }
}

mod readme {
    use super::*;

    /// The shell blocks of the README and of the chapters in docs/, in that order, run as a new
    /// user would (with small trial counts): `cargo run --release -- ARGS` becomes the built
    /// binary, other cargo commands are skipped.
    #[test]
    fn every_shell_block_of_the_readme_and_the_docs_runs() {
        let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
        let mut chapters: Vec<PathBuf> = std::fs::read_dir(root.join("docs"))
            .unwrap()
            .map(|e| e.unwrap().path())
            .filter(|p| p.extension().is_some_and(|e| e == "md"))
            .collect();
        chapters.sort();
        let readme = std::iter::once(root.join("README.md"))
            .chain(chapters)
            .map(|p| std::fs::read_to_string(p).unwrap())
            .collect::<Vec<_>>()
            .join("\n");
        let dir = temp_dir("readme");
        for sub in ["configs", "examples"] {
            std::fs::create_dir_all(dir.join(sub)).unwrap();
            for entry in std::fs::read_dir(root.join(sub)).unwrap() {
                let path = entry.unwrap().path();
                std::fs::copy(&path, dir.join(sub).join(path.file_name().unwrap())).unwrap();
            }
        }
        // the test command itself is this test's caller: a stub stands in for it
        std::fs::create_dir_all(dir.join("tools")).unwrap();
        std::fs::write(dir.join("tools/test-all"), "#!/bin/sh\necho '(skipped: tools/test-all)'\n").unwrap();
        let _ = Command::new("chmod").args(["+x", dir.join("tools/test-all").to_str().unwrap()]).status();
        let shim = r#"
set -euo pipefail
small() {
  local args=() have=0 n=24
  # the factory study has 600 points of costly reports: one trial each
  if [ "${1:-} ${2:-}" = "reproduce factory" ]; then n=1; fi
  while [ $# -gt 0 ]; do
    if [ "$1" = "--trials" ]; then args+=("--trials" "$n"); shift 2; have=1; else args+=("$1"); shift; fi
  done
  case "${args[0]}" in run|reproduce|bench-select) [ $have = 1 ] || args+=("--trials" "$n");; esac
  "$ISAC" "${args[@]}"
}
cargo() {
  if [ "${1:-} ${2:-} ${3:-}" = "run --release --" ]; then shift 3; small "$@"; else echo "(skipped: cargo $*)"; fi
}
"#;
        let mut blocks = 0;
        let mut rest = readme.as_str();
        while let Some(start) = rest.find("```sh\n") {
            let body = &rest[start + 6..];
            let end = body.find("```").unwrap();
            let script = format!("{shim}\n{}", &body[..end]);
            let out = Command::new("bash")
                .arg("-c")
                .arg(&script)
                .current_dir(&dir)
                .env("ISAC", env!("CARGO_BIN_EXE_isac"))
                .output()
                .unwrap();
            assert!(
                out.status.success(),
                "README block failed:\n{}\n--- stderr:\n{}",
                &body[..end],
                stderr(&out)
            );
            blocks += 1;
            rest = &body[end + 3..];
        }
        assert!(blocks >= 10, "only {blocks} shell blocks found");
        for file in [
            "results/fig3.csv",
            "results/merged/fig3.csv",
            "results/dense/dense.csv",
            "results/trace-seed3-trial5.svg",
            "results/beyond/report.md",
        ] {
            assert!(dir.join(file).exists(), "{file} was not written");
        }
    }
}

mod experiments {
    use super::*;

    fn run_dense(dir: &Path, extra: &[&str]) -> Output {
        let file = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../examples/dense.toml");
        let mut args = vec!["run", file.to_str().unwrap(), "--trials", "60", "--out", dir.to_str().unwrap()];
        args.extend_from_slice(extra);
        isac(&args)
    }

    #[test]
    fn a_two_parameter_grid_sweep_gives_every_point_and_default_plots() {
        let dir = temp_dir("grid");
        let out = run_dense(&dir, &[]);
        assert!(out.status.success(), "{}", stderr(&out));
        let csv = read(&dir, "dense.csv");
        let header: Vec<&str> = csv.lines().next().unwrap().split(',').collect();
        assert_eq!(&header[..3], &["point", "selection.k", "frame.feedback_ms"]);
        let rows: Vec<Vec<&str>> = csv.lines().skip(1).map(|l| l.split(',').collect()).collect();
        assert_eq!(rows.len(), 3 * 4 * 2, "K x T_L x methods");
        // the grid in order: K = 3 with T_L = 0..3, then K = 4, ...; J_max follows T_L (eq. 1)
        assert_eq!((rows[0][1], rows[0][2], rows[0][3]), ("3", "0", "10"));
        assert_eq!((rows[7][1], rows[7][2], rows[7][3]), ("3", "3", "2"));
        assert_eq!((rows[8][1], rows[8][2]), ("4", "0"));
        for stem in [
            "dense_error_mean",
            "dense_error_median",
            "dense_iterations",
            "dense_converged",
            "dense_throughput_loss",
        ] {
            let svg = read(&dir, &format!("{stem}.svg"));
            roxmltree::Document::parse(&svg).unwrap_or_else(|e| panic!("{stem}.svg: {e}"));
            assert!(dir.join(format!("{stem}.png")).exists());
        }
    }

    /// A track's statistics (docs/tracking.md): the same bytes from 1 and 2 threads, from
    /// shards merged, and kept as streaming statistics above `exact_trials`; the table has its
    /// track columns.
    #[test]
    fn track_tables_are_the_same_for_any_threads_and_shards() {
        let file = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../examples/track.toml");
        let run = |dir: &Path, extra: &[&str]| {
            let mut args =
                vec!["run", file.to_str().unwrap(), "--trials", "40", "--out", dir.to_str().unwrap()];
            args.extend_from_slice(extra);
            let out = isac(&args);
            assert!(out.status.success(), "{}", stderr(&out));
        };
        let whole = temp_dir("track-whole");
        run(&whole, &["--threads", "1"]);
        let csv = read(&whole, "track.csv");
        let header: Vec<&str> = csv.lines().next().unwrap().split(',').collect();
        for col in ["tracks", "epochs_per_track", "track_rmse_m", "track_loss_rate", "tracker_resets"] {
            assert!(header.contains(&col), "no {col} column");
        }
        let row: Vec<&str> = csv.lines().nth(1).unwrap().split(',').collect();
        let at = |name: &str| row[header.iter().position(|h| *h == name).unwrap()];
        assert_eq!((at("trials"), at("tracks"), at("epochs_per_track")), ("3600", "40", "90"));
        let two = temp_dir("track-two");
        run(&two, &["--threads", "2"]);
        assert_eq!(read(&two, "track.csv"), csv);
        let parts = temp_dir("track-parts");
        for i in ["0/2", "1/2"] {
            run(&parts, &["--shard", i]);
        }
        let merged = temp_dir("track-merged");
        let out = isac(&[
            "merge",
            parts.join("track.part-0-of-2").to_str().unwrap(),
            parts.join("track.part-1-of-2").to_str().unwrap(),
            "--out",
            merged.to_str().unwrap(),
        ]);
        assert!(out.status.success(), "{}", stderr(&out));
        assert_eq!(read(&merged, "track.csv"), csv);
    }

    #[test]
    fn shards_merge_into_the_unsharded_results() {
        let whole = temp_dir("whole");
        assert!(run_dense(&whole, &[]).status.success());
        for n in 1..=3u32 {
            let parts = temp_dir(&format!("parts{n}"));
            let mut files = Vec::new();
            for i in 0..n {
                let shard = format!("{i}/{n}");
                let out = run_dense(&parts, &["--shard", &shard]);
                assert!(out.status.success(), "{}", stderr(&out));
                files.push(parts.join(format!("dense.part-{i}-of-{n}")));
            }
            let merged = temp_dir(&format!("merged{n}"));
            let mut args = vec!["merge".to_string()];
            args.extend(files.iter().rev().map(|f| f.to_str().unwrap().to_string()));
            args.extend(["--out".to_string(), merged.to_str().unwrap().to_string()]);
            let out = isac(&args.iter().map(String::as_str).collect::<Vec<_>>());
            assert!(out.status.success(), "{}", stderr(&out));
            assert_eq!(read(&whole, "dense.csv"), read(&merged, "dense.csv"), "{n} shards");
            // the shards' registers are not known to merge
            assert!(read(&merged, "dense.json").contains("\"registers\": null"), "{n} shards");
        }
    }

    /// examples/dense.toml with streaming statistics at any trial count (`exact_trials = 0`).
    fn streaming_dense(dir: &Path) -> PathBuf {
        let file = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../examples/dense.toml");
        let text = std::fs::read_to_string(file).unwrap().replacen(
            "[experiment]",
            "[experiment]\nexact_trials = 0",
            1,
        );
        let path = dir.join("dense-streaming.toml");
        std::fs::write(&path, text).unwrap();
        path
    }

    #[test]
    fn streaming_statistics_give_the_same_bytes_for_any_threads_shards_and_resumes() {
        let src = temp_dir("stream-src");
        let file = streaming_dense(&src);
        let run = |dir: &Path, extra: &[&str]| {
            let mut args =
                vec!["run", file.to_str().unwrap(), "--trials", "300", "--out", dir.to_str().unwrap()];
            args.extend_from_slice(extra);
            let out = isac(&args);
            assert!(out.status.success() || extra.contains(&"--stop-after-groups"), "{}", stderr(&out));
            out
        };
        let whole = temp_dir("stream-whole");
        run(&whole, &["--threads", "2"]);
        let sidecar = read(&whole, "dense.json");
        assert!(
            sidecar.contains("\"storage\": \"streaming\"")
                && sidecar.contains("\"relative_accuracy\": 0.001")
        );
        let one = temp_dir("stream-one");
        run(&one, &["--threads", "1"]);
        assert_eq!(read(&whole, "dense.csv"), read(&one, "dense.csv"), "1 and 2 threads");
        // shards whose boundaries cut the 64-trial leaves (300 / 3 = 100), merged
        let parts = temp_dir("stream-parts");
        let files: Vec<String> = (0..3)
            .map(|i| {
                run(&parts, &["--shard", &format!("{i}/3")]);
                parts.join(format!("dense.part-{i}-of-3")).to_str().unwrap().to_string()
            })
            .collect();
        let merged = temp_dir("stream-merged");
        let mut args: Vec<&str> = vec!["merge"];
        args.extend(files.iter().map(String::as_str));
        args.extend(["--out", merged.to_str().unwrap()]);
        let out = isac(&args);
        assert!(out.status.success(), "{}", stderr(&out));
        assert_eq!(read(&whole, "dense.csv"), read(&merged, "dense.csv"), "3 shards merged");
        // an interrupted run resumed from its checkpoints (which carry the sketches)
        let resumed = temp_dir("stream-resumed");
        run(&resumed, &["--stop-after-groups", "2"]);
        run(&resumed, &["--resume"]);
        assert_eq!(read(&whole, "dense.csv"), read(&resumed, "dense.csv"), "resumed");
    }

    #[test]
    fn merge_refuses_parts_that_do_not_belong_together() {
        let a = temp_dir("mixa");
        let b = temp_dir("mixb");
        assert!(run_dense(&a, &["--shard", "0/2"]).status.success());
        assert!(run_dense(&a, &["--shard", "1/2"]).status.success());
        assert!(run_dense(&b, &["--shard", "1/2", "--seed", "99"]).status.success());
        let part = |d: &Path, i: u32| d.join(format!("dense.part-{i}-of-2")).to_str().unwrap().to_string();
        let out_dir = temp_dir("mixout");
        let merge = |files: &[String]| {
            let mut args: Vec<&str> = vec!["merge"];
            args.extend(files.iter().map(String::as_str));
            args.extend(["--out", out_dir.to_str().unwrap()]);
            isac(&args)
        };
        let out = merge(&[part(&a, 0), part(&b, 1)]);
        assert_eq!(out.status.code(), Some(2));
        assert!(stderr(&out).contains("the seed differs"), "{}", stderr(&out));
        let out = merge(&[part(&a, 0)]);
        assert_eq!(out.status.code(), Some(2));
        assert!(stderr(&out).contains("exactly once"), "{}", stderr(&out));
        let out = merge(&[part(&a, 0), part(&a, 0), part(&a, 1)]);
        assert_eq!(out.status.code(), Some(2));
        let garbage = out_dir.join("garbage.part");
        std::fs::write(&garbage, "not a part").unwrap();
        let out = merge(&[garbage.to_str().unwrap().to_string()]);
        assert_eq!(out.status.code(), Some(2));
        assert!(stderr(&out).contains("not an isac part file"), "{}", stderr(&out));
    }

    /// Rewrites the JSON header of a part file with `edit` and signs it again (a new end marker
    /// with the length and SHA-256 of the new content), as a forger would: the checksum then
    /// passes, and only the header-against-payload checks stand between the forgery and a merge.
    fn forge(path: &Path, edits: &[(&str, &str)]) {
        use sha2::{Digest, Sha256};
        let bytes = std::fs::read(path).unwrap();
        let body = &bytes[..bytes.len() - 48];
        let split = body.iter().position(|&b| b == b'\n').unwrap();
        let mut header = String::from_utf8(body[..split].to_vec()).unwrap();
        for (from, to) in edits {
            assert!(header.contains(from), "{from} not in {header}");
            header = header.replacen(from, to, 1);
        }
        let mut forged = header.into_bytes();
        forged.extend_from_slice(&body[split..]);
        let digest = Sha256::digest(&forged);
        let len = forged.len() as u64;
        forged.extend_from_slice(b"ISACEND\x06");
        forged.extend_from_slice(&len.to_le_bytes());
        forged.extend_from_slice(&digest);
        std::fs::write(path, forged).unwrap();
    }

    #[test]
    fn merge_refuses_a_re_signed_part_whose_header_claims_what_its_payload_does_not_hold() {
        let dir = temp_dir("forged");
        let file = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../examples/dense.toml");
        let shard = |i: &str| {
            let out = isac(&[
                "run",
                file.to_str().unwrap(),
                "--trials",
                "400",
                "--shard",
                i,
                "--out",
                dir.to_str().unwrap(),
            ]);
            assert!(out.status.success(), "{}", stderr(&out));
        };
        shard("0/2");
        let part = dir.join("dense.part-0-of-2");
        let good = std::fs::read(&part).unwrap();
        let out_dir = temp_dir("forged-out");
        let merge = |p: &Path| isac(&["merge", p.to_str().unwrap(), "--out", out_dir.to_str().unwrap()]);
        // the forgery of the issue: one shard of 400 trials, trials 0..400; the payload holds 0..200
        forge(&part, &[("\"shards\":2", "\"shards\":1"), ("\"end\":200", "\"end\":400")]);
        let out = merge(&part);
        assert_eq!(out.status.code(), Some(2), "{}", stderr(&out));
        let e = stderr(&out);
        assert!(e.contains(part.to_str().unwrap()) && e.contains("field `trial_range`"), "{e}");
        assert!(e.contains("holds trials 0..200"), "{e}");
        assert!(!out_dir.join("dense.csv").exists() && !out_dir.join("dense.json").exists());
        // the shard count alone: shard 0 of 1 covers every trial, not the 0..200 it claims
        std::fs::write(&part, &good).unwrap();
        forge(&part, &[("\"shards\":2", "\"shards\":1")]);
        let out = merge(&part);
        assert_eq!(out.status.code(), Some(2));
        assert!(
            stderr(&out).contains("field `trial_range` = 0..200: shard 0 of 1 of 400 trials covers 0..400"),
            "{}",
            stderr(&out)
        );
        // a shard index beyond the shards
        std::fs::write(&part, &good).unwrap();
        forge(&part, &[("\"shard\":0", "\"shard\":5")]);
        let out = merge(&part);
        assert_eq!(out.status.code(), Some(2));
        assert!(stderr(&out).contains("field `shard` = 5"), "{}", stderr(&out));
        // a group list that is not the experiment's
        std::fs::write(&part, &good).unwrap();
        forge(&part, &[("\"groups\":[0,1,", "\"groups\":[1,0,")]);
        let out = merge(&part);
        assert_eq!(out.status.code(), Some(2));
        assert!(stderr(&out).contains("field `groups`"), "{}", stderr(&out));
        // a part another isac version computed (its configuration's hash the same)
        std::fs::write(&part, &good).unwrap();
        let version = format!("\"version\":\"{}\"", env!("CARGO_PKG_VERSION"));
        forge(&part, &[(version.as_str(), "\"version\":\"0.0.1\"")]);
        let out = merge(&part);
        assert_eq!(out.status.code(), Some(2));
        let expected = format!("computed by isac 0.0.1, this is isac {}", env!("CARGO_PKG_VERSION"));
        assert!(stderr(&out).contains(&expected), "{}", stderr(&out));
        // the untouched part still reads (it merges with its sibling)
        std::fs::write(&part, &good).unwrap();
        shard("1/2");
        let sibling = dir.join("dense.part-1-of-2");
        let out = isac(&[
            "merge",
            part.to_str().unwrap(),
            sibling.to_str().unwrap(),
            "--out",
            out_dir.to_str().unwrap(),
        ]);
        assert!(out.status.success(), "{}", stderr(&out));
    }

    #[test]
    fn an_interrupted_run_resumes_with_only_the_missing_groups() {
        let whole = temp_dir("resume-whole");
        assert!(run_dense(&whole, &[]).status.success());
        let dir = temp_dir("resume");
        let out = run_dense(&dir, &["--stop-after-groups", "2"]);
        assert_eq!(out.status.code(), Some(1), "{}", stderr(&out));
        assert!(stderr(&out).contains("--resume"));
        let checkpoints = std::fs::read_dir(dir.join(".isac-checkpoints")).unwrap().count();
        assert_eq!(checkpoints, 2);
        assert!(!dir.join("dense.csv").exists());
        let out = run_dense(&dir, &["--resume"]);
        assert!(out.status.success(), "{}", stderr(&out));
        let stdout = String::from_utf8_lossy(&out.stdout);
        assert!(stdout.contains("(2 of 3 groups from checkpoints)"), "{stdout}");
        assert_eq!(read(&whole, "dense.csv"), read(&dir, "dense.csv"));
        assert!(!dir.join(".isac-checkpoints").exists(), "checkpoints are removed after success");
    }
}

/// Faults of a real run (issue: proven, tamper-evident results): a crash, corrupt files,
/// mixed hardware, an output directory that cannot take the results.
mod faults {
    use super::*;
    use std::os::unix::process::ExitStatusExt;

    fn run_dense(dir: &Path, extra: &[&str]) -> Output {
        let file = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../examples/dense.toml");
        let mut args = vec!["run", file.to_str().unwrap(), "--trials", "60", "--out", dir.to_str().unwrap()];
        args.extend_from_slice(extra);
        isac(&args)
    }

    /// Every output file of a run, by name, with its bytes (the JSON sidecars hold the command
    /// line and the wall time, so they are left out).
    fn outputs(dir: &Path) -> Vec<(String, Vec<u8>)> {
        let mut files: Vec<(String, Vec<u8>)> = std::fs::read_dir(dir)
            .unwrap()
            .map(|e| e.unwrap().path())
            .filter(|p| p.is_file() && p.extension().is_some_and(|e| e != "json"))
            .map(|p| (p.file_name().unwrap().to_string_lossy().into_owned(), std::fs::read(&p).unwrap()))
            .collect();
        files.sort();
        files
    }

    #[test]
    fn a_run_killed_with_sigkill_resumes_to_the_unsharded_bytes() {
        let whole = temp_dir("kill-whole");
        assert!(run_dense(&whole, &[]).status.success());
        let dir = temp_dir("kill");
        let out = run_dense(&dir, &["--kill-after-groups", "2"]);
        assert_eq!(out.status.signal(), Some(9), "killed by SIGKILL: {:?} {}", out.status, stderr(&out));
        assert_eq!(std::fs::read_dir(dir.join(".isac-checkpoints")).unwrap().count(), 2);
        assert!(!dir.join("dense.csv").exists(), "no result after the crash");
        let out = run_dense(&dir, &["--resume"]);
        assert!(out.status.success(), "{}", stderr(&out));
        assert!(String::from_utf8_lossy(&out.stdout).contains("(2 of 3 groups from checkpoints)"));
        assert_eq!(outputs(&whole), outputs(&dir), "the resumed run's files are the unsharded run's");
    }

    #[test]
    fn a_corrupt_or_truncated_checkpoint_is_computed_again_and_the_user_told() {
        let whole = temp_dir("ckpt-whole");
        assert!(run_dense(&whole, &[]).status.success());
        for (case, damage) in [("flip", 0usize), ("cut", 1)] {
            let dir = temp_dir(&format!("ckpt-{case}"));
            let out = run_dense(&dir, &["--stop-after-groups", "2"]);
            assert_eq!(out.status.code(), Some(1), "{}", stderr(&out));
            let ckpts = dir.join(".isac-checkpoints");
            let mut files: Vec<PathBuf> =
                std::fs::read_dir(&ckpts).unwrap().map(|e| e.unwrap().path()).collect();
            files.sort();
            let mut bytes = std::fs::read(&files[0]).unwrap();
            if damage == 0 {
                let mid = bytes.len() / 2;
                bytes[mid] ^= 0x01;
            } else {
                bytes.truncate(bytes.len() - 10);
            }
            std::fs::write(&files[0], &bytes).unwrap();
            let out = run_dense(&dir, &["--resume"]);
            assert!(out.status.success(), "{}", stderr(&out));
            let err = stderr(&out);
            assert!(err.contains("warning: checkpoint not used"), "{err}");
            assert!(
                err.contains(if damage == 0 { "checksum mismatch" } else { "truncated at byte" }),
                "{err}"
            );
            assert!(String::from_utf8_lossy(&out.stdout).contains("(1 of 3 groups from checkpoints)"));
            assert_eq!(outputs(&whole), outputs(&dir), "{case}");
        }
    }

    #[test]
    fn shards_computed_with_different_registers_merge_to_the_unsharded_bytes() {
        let whole = temp_dir("regs-whole");
        assert!(run_dense(&whole, &[]).status.success());
        let parts = temp_dir("regs-parts");
        let mut files = Vec::new();
        for (i, registers) in ["baseline", "avx2", "avx512"].iter().enumerate() {
            let shard = format!("{i}/3");
            let out = run_dense(&parts, &["--shard", &shard, "--registers", registers]);
            assert!(out.status.success(), "{}", stderr(&out));
            files.push(parts.join(format!("dense.part-{i}-of-3")).to_str().unwrap().to_string());
        }
        let merged = temp_dir("regs-merged");
        let mut args: Vec<&str> = vec!["merge"];
        args.extend(files.iter().map(String::as_str));
        args.extend(["--out", merged.to_str().unwrap()]);
        let out = isac(&args);
        assert!(out.status.success(), "{}", stderr(&out));
        assert_eq!(outputs(&whole), outputs(&merged));
        // the merged sidecar lists the parts it came from, with their checksums
        let sidecar: serde_json::Value = serde_json::from_str(&read(&merged, "dense.json")).unwrap();
        let listed = sidecar["merged_from"].as_array().unwrap();
        assert_eq!(listed.len(), 3);
        assert!(listed.iter().all(|p| p["sha256"].as_str().is_some_and(|h| h.len() == 64)), "{sidecar}");
        assert_eq!(listed[1]["file"], "dense.part-1-of-3");
    }

    /// Makes `dir` impossible to write into, whoever runs the test (root ignores the mode
    /// bits: then the immutable attribute, or a read-only mount); returns how to undo it.
    fn make_read_only(dir: &Path) -> Box<dyn Fn()> {
        let writable = |d: &Path| {
            let probe = d.join("probe");
            let ok = std::fs::write(&probe, b"").is_ok();
            let _ = std::fs::remove_file(&probe);
            ok
        };
        let sh = |cmd: &str| Command::new("sh").arg("-c").arg(cmd).output().is_ok_and(|o| o.status.success());
        let d = dir.to_str().unwrap().to_string();
        sh(&format!("chmod 555 '{d}'"));
        if !writable(dir) {
            return Box::new(move || {
                sh(&format!("chmod 755 '{d}'"));
            });
        }
        sh(&format!("chmod 755 '{d}'"));
        if sh(&format!("chattr +i '{d}'")) && !writable(dir) {
            return Box::new(move || {
                sh(&format!("chattr -i '{d}'"));
            });
        }
        sh(&format!("chattr -i '{d}'"));
        if sh(&format!("mount -t tmpfs -o ro,size=64k tmpfs '{d}'")) && !writable(dir) {
            return Box::new(move || {
                sh(&format!("umount '{d}'"));
            });
        }
        panic!("cannot make {d} read-only here (mode bits, chattr +i and a read-only mount all failed)");
    }

    #[test]
    fn an_output_directory_that_cannot_be_written_is_a_clear_error_and_leaves_nothing() {
        // read-only
        let dir = temp_dir("readonly");
        let undo = make_read_only(&dir);
        let out = run_dense(&dir, &[]);
        undo();
        assert_eq!(out.status.code(), Some(2), "{}", stderr(&out));
        assert!(stderr(&out).contains("the output directory cannot be written"), "{}", stderr(&out));
        assert_eq!(std::fs::read_dir(&dir).unwrap().count(), 0, "nothing left behind");
        // a file where the output directory should be
        let file = temp_dir("file-in-the-way").join("results");
        std::fs::write(&file, b"not a directory").unwrap();
        let out = run_dense(&file, &[]);
        assert_eq!(out.status.code(), Some(2), "{}", stderr(&out));
        assert!(stderr(&out).contains("a file is in the way"), "{}", stderr(&out));
        assert_eq!(std::fs::read(&file).unwrap(), b"not a directory");
        // a directory where an output file should be: refused before any work
        let dir = temp_dir("dir-in-the-way");
        std::fs::create_dir_all(dir.join("dense.csv")).unwrap();
        let out = run_dense(&dir, &[]);
        assert_eq!(out.status.code(), Some(2), "{}", stderr(&out));
        assert!(stderr(&out).contains("`dense.csv` is in the way"), "{}", stderr(&out));
        assert_eq!(std::fs::read_dir(&dir).unwrap().count(), 1, "nothing written beside it");
        // merge checks its output directory the same way
        let parts = temp_dir("ro-merge-parts");
        assert!(run_dense(&parts, &["--shard", "0/1"]).status.success());
        let target = temp_dir("ro-merge");
        let undo = make_read_only(&target);
        let part = parts.join("dense.part-0-of-1");
        let out = isac(&["merge", part.to_str().unwrap(), "--out", target.to_str().unwrap()]);
        undo();
        assert_eq!(out.status.code(), Some(2), "{}", stderr(&out));
        assert!(stderr(&out).contains("cannot be written"), "{}", stderr(&out));
        assert_eq!(std::fs::read_dir(&target).unwrap().count(), 0);
    }
}

/// The cluster files the docs show are the ones the SLURM check submits.
mod cluster_docs {
    use super::*;

    #[test]
    fn the_docs_show_the_job_scripts_the_slurm_check_submits() {
        let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
        let doc = std::fs::read_to_string(root.join("docs/cluster.md")).unwrap();
        for script in ["tools/slurm/isac-array.sbatch", "tools/slurm/isac-merge.sbatch"] {
            let text = std::fs::read_to_string(root.join(script)).unwrap();
            assert!(
                doc.contains(&format!("```bash\n{}```", text)),
                "docs/cluster.md does not show {script} as it is"
            );
            assert!(std::fs::read_to_string(root.join("tools/slurm-check")).unwrap().contains(script));
        }
        let dockerfile = std::fs::read_to_string(root.join("Dockerfile")).unwrap();
        assert!(
            dockerfile.contains("AS build") && dockerfile.contains("COPY configs"),
            "the Dockerfile's stages"
        );
        assert!(doc.contains("the Dockerfile of this repository"));
    }
}

mod edge_server_on_reports {
    use super::*;

    fn example(name: &str) -> String {
        Path::new(env!("CARGO_MANIFEST_DIR")).join("../../examples").join(name).to_str().unwrap().to_string()
    }

    #[test]
    fn localize_recovers_the_hand_made_target() {
        // examples/reports.*: exact ranges (one given as RSS) from a target at (70, 60) m
        for file in ["reports.json", "reports.csv"] {
            let out = isac(&["localize", &example(file), "--json"]);
            assert!(out.status.success(), "{}", stderr(&out));
            let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
            let (x, y) = (v["estimate"]["x"].as_f64().unwrap(), v["estimate"]["y"].as_f64().unwrap());
            assert!((x - 70.0).abs() < 1e-4 && (y - 60.0).abs() < 1e-4, "{file}: ({x}, {y})");
            let residuals = v["residuals"].as_array().unwrap();
            assert_eq!(residuals.len(), 4);
            assert!(residuals.iter().all(|r| r["residual_m"].as_f64().unwrap().abs() < 1e-4));
            assert_eq!(v["next_subset"].as_array().unwrap().len(), 3);
            let e = &v["ellipse"];
            assert!(e["major_m"].as_f64().unwrap() >= e["minor_m"].as_f64().unwrap());
            assert!(e["minor_m"].as_f64().unwrap() > 0.0);
        }
        let text = isac(&["localize", &example("reports.json")]);
        assert!(String::from_utf8_lossy(&text.stdout).contains("estimate: (70.0000, 60.0000) m"));
    }

    /// examples/reports_hall.json: six APs in a 60 × 40 m hall, the target at (20, 20) m, and
    /// the two APs behind machines (examples/hall_plan.csv) reporting 4 m long (a reflection).
    /// Without the plan the estimate is metres off and flagged; with it the blocked reports are
    /// set aside, the target is found, the fit is consistent and the next subset avoids them.
    #[test]
    fn localize_with_a_floor_plan_sets_aside_the_blocked_aps() {
        let refused = |out: &Output, needle: &str| {
            assert_eq!(out.status.code(), Some(2), "{}", stderr(out));
            assert!(stderr(out).contains(needle), "`{needle}` not in: {}", stderr(out));
            assert!(!stderr(out).contains("panicked"));
        };
        let value = |out: &Output| -> serde_json::Value {
            assert!(out.status.success(), "{}", stderr(out));
            serde_json::from_slice(&out.stdout).unwrap()
        };
        let at = |v: &serde_json::Value| {
            (v["estimate"]["x"].as_f64().unwrap(), v["estimate"]["y"].as_f64().unwrap())
        };
        let plain = value(&isac(&["localize", &example("reports_hall.json"), "--json"]));
        let (x, y) = at(&plain);
        assert!((x - 20.0).hypot(y - 20.0) > 1.0, "({x}, {y})");
        assert_eq!(plain["fit"]["consistent"], false);
        assert!(plain["residuals"].as_array().unwrap().iter().all(|r| r["visible"].is_null()));
        let args =
            ["localize", &example("reports_hall.json"), "--hall-plan", &example("hall_plan.csv"), "--json"];
        let mapped = value(&isac(&args));
        let (x, y) = at(&mapped);
        assert!((x - 20.0).hypot(y - 20.0) < 1e-6, "({x}, {y})");
        assert_eq!(mapped["set_aside"], serde_json::json!([1, 2]));
        assert_eq!(mapped["fit"]["consistent"], true);
        assert_eq!(mapped["fit"]["dof"], 2);
        let visible: Vec<bool> =
            mapped["residuals"].as_array().unwrap().iter().map(|r| r["visible"].as_bool().unwrap()).collect();
        assert_eq!(visible, [true, false, false, true, true, true]);
        let next: Vec<u64> =
            mapped["next_subset"].as_array().unwrap().iter().map(|a| a.as_u64().unwrap()).collect();
        assert!(!next.contains(&1) && !next.contains(&2), "{next:?}");
        assert!(mapped["warnings"].as_array().unwrap().is_empty(), "{}", mapped["warnings"]);
        let text = isac(&args[..4]);
        assert!(
            String::from_utf8_lossy(&text.stdout)
                .contains("set aside (out of the estimate and the fit): APs [1, 2]")
        );
        // the same plan inline, the exclusion switched off: the blocked reports are fused, and
        // the warning says the plan predicts them blocked
        let dir = temp_dir("localize-hall");
        let base: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(example("reports_hall.json")).unwrap()).unwrap();
        let plan =
            "[[34, 14, 40, 26, 3.0], [4, 16, 10, 22, 2.5], [44, 2, 52, 8, 4.0], [40, 32, 50, 37, 2.0]]";
        let with = |name: &str, hall: &str| {
            let mut v = base.clone();
            v["hall"] = serde_json::from_str(hall).unwrap();
            let f = dir.join(name);
            std::fs::write(&f, v.to_string()).unwrap();
            f
        };
        let f = with("off.json", &format!("{{\"machines\": {plan}, \"exclude_blocked\": false}}"));
        let off = value(&isac(&["localize", f.to_str().unwrap(), "--json"]));
        assert_eq!(at(&off), at(&plain));
        assert!(off["warnings"].to_string().contains("predicts AP(s) [1, 2] blocked"), "{}", off["warnings"]);
        // bad plans name the field
        for (name, hall, needle) in [
            ("out.json", "{\"machines\": [[50, 1, 70, 2, 1.0]]}", "hall.machines[0]"),
            ("high.json", "{\"machines\": [[5, 1, 7, 2, 12.0]]}", "above the ceiling"),
            ("flat.json", "{\"machines\": [[5, 1, 5, 2, 1.0]]}", "hall.machines[0]"),
            ("ap-in.json", "{\"machines\": [[29, -0.5, 31, 0.5, 3.0]]}", "aps[4]"),
            ("ceiling.json", "{\"machines\": [], \"ceiling_m\": -1}", "hall.ceiling_m"),
            ("target.json", "{\"machines\": [], \"target_height_m\": 11}", "hall.target_height_m"),
            ("unknown.json", "{\"machines\": [], \"height\": 3}", "height"),
        ] {
            let mut v = base.clone();
            if name == "ap-in.json" {
                v["region"]["y_min"] = serde_json::json!(-1.0);
            }
            v["hall"] = serde_json::from_str(hall).unwrap();
            let f = dir.join(name);
            std::fs::write(&f, v.to_string()).unwrap();
            refused(&isac(&["localize", f.to_str().unwrap()]), needle);
        }
        let f = with("both.json", &format!("{{\"machines\": {plan}}}"));
        let both = isac(&["localize", f.to_str().unwrap(), "--hall-plan", &example("hall_plan.csv")]);
        refused(&both, "--hall-plan");
        refused(
            &isac(&["localize", &example("reports_hall.json"), "--hall-plan", "no-such.csv"]),
            "--hall-plan",
        );
    }

    /// Reports from a user's own deployment: the feasible region is the APs' (or the user's),
    /// never the simulation's default 200 × 200 m; an estimate on its boundary and reports
    /// inconsistent with their variances are flagged; a range no target in the region can
    /// give is refused, naming the report.
    #[test]
    fn real_deployments_are_localized_in_their_own_region_and_bad_fits_are_flagged() {
        let dir = temp_dir("realdeploy");
        let body = |aps: &[(f64, f64)], ranges: &[f64], extra: &str| {
            let aps_json: Vec<String> =
                aps.iter().map(|(x, y)| format!("{{\"x\": {x}, \"y\": {y}}}")).collect();
            let reps: Vec<String> = ranges
                .iter()
                .enumerate()
                .map(|(i, d)| format!("{{\"ap\": {i}, \"range_m\": {d}, \"samples\": 168}}"))
                .collect();
            format!("{{\"aps\": [{}], \"reports\": [{}]{extra}}}", aps_json.join(", "), reps.join(", "))
        };
        let exact = |aps: &[(f64, f64)], t: (f64, f64)| -> Vec<f64> {
            aps.iter().map(|a| (a.0 - t.0).hypot(a.1 - t.1)).collect()
        };
        let run = |name: &str, text: String| {
            let f = dir.join(name);
            std::fs::write(&f, text).unwrap();
            isac(&["localize", f.to_str().unwrap(), "--json"])
        };
        let json = |out: &Output| -> serde_json::Value {
            assert!(out.status.success(), "{}", stderr(out));
            serde_json::from_slice(&out.stdout).unwrap()
        };
        // APs in [300, 600]², a target at (451, 448): the paper's area would pin it at (200, 200)
        let far = [(300.0, 300.0), (600.0, 320.0), (450.0, 600.0), (320.0, 580.0), (580.0, 560.0)];
        for (name, aps, target) in [
            ("far.json", &far[..], (451.0, 448.0)),
            ("origin.json", &[(-50.0, -40.0), (60.0, -30.0), (10.0, 70.0), (-40.0, 50.0)][..], (-20.0, 10.0)),
        ] {
            let v = json(&run(name, body(aps, &exact(aps, target), "")));
            let (x, y) = (v["estimate"]["x"].as_f64().unwrap(), v["estimate"]["y"].as_f64().unwrap());
            assert!((x - target.0).abs() < 1e-6 && (y - target.1).abs() < 1e-6, "{name}: ({x}, {y})");
            assert_eq!(v["on_boundary"], false, "{name}");
            assert_eq!(v["fit"]["consistent"], true, "{name}");
            assert!(v["warnings"].as_array().unwrap().is_empty(), "{name}: {}", v["warnings"]);
        }
        // a region that excludes the target: the estimate ends on its boundary, and says so
        let out = run(
            "fenced.json",
            body(
                &far,
                &exact(&far, (451.0, 448.0)),
                ", \"region\": {\"x_min\": 0, \"x_max\": 400, \"y_min\": 0, \"y_max\": 400}",
            ),
        );
        let v = json(&out);
        assert_eq!(v["on_boundary"], true);
        assert!(v["warnings"].as_array().unwrap().iter().any(|w| w.as_str().unwrap().contains("boundary")));
        let f = dir.join("fenced.json");
        let text = String::from_utf8_lossy(&isac(&["localize", f.to_str().unwrap()]).stdout).to_string();
        assert!(text.contains("ON THE REGION'S BOUNDARY"), "{text}");
        // three mutually inconsistent 1 m ranges: a fit, but flagged, the worst report named
        let tri = [(0.0, 0.0), (100.0, 0.0), (0.0, 100.0)];
        let v = json(&run("inconsistent.json", body(&tri, &[1.0, 1.0, 1.0], "")));
        assert_eq!(v["fit"]["consistent"], false);
        assert!(v["fit"]["p_value"].as_f64().unwrap() < 1e-3);
        let w = v["warnings"].as_array().unwrap();
        assert!(
            w.iter().any(|w| w.as_str().unwrap().contains("inconsistent")
                && w.as_str().unwrap().contains("the worst is AP")),
            "{w:?}"
        );
        // exact ranges pass the same test (χ² ≈ 0)
        let v = json(&run("exact.json", body(&tri, &exact(&tri, (30.0, 40.0)), "")));
        assert_eq!(v["fit"]["consistent"], true);
        // one range of 10⁹ m among exact ones: bad input, naming the report
        let mut ranges = exact(&far, (451.0, 448.0));
        ranges[3] = 1e9;
        let out = run("huge.json", body(&far, &ranges, ""));
        assert_eq!(out.status.code(), Some(2), "{}", stderr(&out));
        assert!(stderr(&out).contains("reports[3].range_m"), "{}", stderr(&out));
        // a malformed region is bad input, naming it
        let out = run(
            "badregion.json",
            body(
                &far,
                &exact(&far, (451.0, 448.0)),
                ", \"region\": {\"x_min\": 5, \"x_max\": 1, \"y_min\": 0, \"y_max\": 9}",
            ),
        );
        assert_eq!(out.status.code(), Some(2));
        assert!(stderr(&out).contains("`region`"), "{}", stderr(&out));
    }

    #[test]
    fn collinear_reporting_aps_are_flagged_as_ambiguous() {
        let dir = temp_dir("collinear");
        let f = dir.join("c.json");
        let body = r#"{"aps": [{"x": 0, "y": 0}, {"x": 50, "y": 0}, {"x": 100, "y": 0}, {"x": 50, "y": 80}],
            "reports": [{"ap": 0, "range_m": 58.31, "samples": 168}, {"ap": 1, "range_m": 30.0, "samples": 168},
                        {"ap": 2, "range_m": 58.31, "samples": 168}]}"#;
        std::fs::write(&f, body).unwrap();
        let out = isac(&["localize", f.to_str().unwrap(), "--json"]);
        assert!(out.status.success(), "{}", stderr(&out));
        let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
        let warnings = v["warnings"].as_array().unwrap();
        assert!(warnings.iter().any(|w| w.as_str().unwrap().contains("collinear")), "{warnings:?}");
        // the estimate is one of the two mirror images (50, ±30)
        assert!((v["estimate"]["y"].as_f64().unwrap().abs() - 30.0).abs() < 0.05);
    }

    #[test]
    fn malformed_reports_name_the_line_or_field() {
        let dir = temp_dir("badreports");
        let csv = std::fs::read_to_string(example("reports.csv")).unwrap();
        let cases = [
            ("a.csv", csv.replacen(",168", ",many", 1), "line 2, field `samples`"),
            ("b.csv", csv.replacen("10,10", "10,ten", 1), "line 2, field `y`"),
            ("c.csv", csv.replacen("ap,x,y", "ap,x,z", 1), "line 1: the header"),
            (
                "d.json",
                std::fs::read_to_string(example("reports.json")).unwrap().replacen(
                    "\"ap\": 2",
                    "\"ap\": 9",
                    1,
                ),
                "reports[2].ap = 9",
            ),
            ("e.json", "{\"aps\": [}".to_string(), "line 1 column"),
            // found by fuzzing: a finite but absurd range gave an infinite sigma
            (
                "g.csv",
                csv.replacen("110.45361", "1777777777777777777777777777777710.45361", 1),
                "must lie in [1e-6, 1e9] m",
            ),
            (
                "f.json",
                std::fs::read_to_string(example("reports.json")).unwrap().replacen(
                    "\"samples\": 168",
                    "\"samples\": 0",
                    1,
                ),
                "reports[0].samples = 0",
            ),
        ];
        for (name, body, needle) in cases {
            let f = dir.join(name);
            std::fs::write(&f, body).unwrap();
            let out = isac(&["localize", f.to_str().unwrap()]);
            assert_eq!(out.status.code(), Some(2), "{name}: {}", stderr(&out));
            assert!(stderr(&out).contains(needle), "{name}: `{needle}` not in {}", stderr(&out));
        }
    }

    #[test]
    fn trace_draws_every_selected_ap() {
        let dir = temp_dir("trace");
        let cfg = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../configs/fig4.toml");
        let out = isac(&[
            "trace",
            "--seed",
            "3",
            "--trial",
            "5",
            "--config",
            cfg.to_str().unwrap(),
            "--out",
            dir.to_str().unwrap(),
        ]);
        assert!(out.status.success(), "{}", stderr(&out));
        let svg = read(&dir, "trace-seed3-trial5.svg");
        let doc = roxmltree::Document::parse(&svg).unwrap();
        let texts: Vec<String> = doc
            .descendants()
            .filter(|n| n.has_tag_name("text"))
            .filter_map(|n| n.text())
            .map(|t| t.trim().to_string())
            .collect();
        let json: serde_json::Value = serde_json::from_str(&read(&dir, "trace-seed3-trial5.json")).unwrap();
        let iterations = json["iterations"].as_array().unwrap();
        assert!(!iterations.is_empty());
        for it in iterations {
            for ap in it["subset"].as_array().unwrap() {
                let label = format!("AP {}", ap.as_u64().unwrap());
                assert!(texts.iter().any(|t| t == &label), "{label} is not drawn");
            }
        }
        assert!(std::fs::read(dir.join("trace-seed3-trial5.png")).unwrap().starts_with(b"\x89PNG"));
    }

    /// `isac track` on the shipped example: the picture (SVG with its three panels' captions,
    /// PNG), one CSV row per epoch whose errors are the distances of its columns and whose
    /// judged epochs follow the burn-in, and the sidecar's RMSE of those rows; a file that is
    /// not a track is refused (exit 2).
    #[test]
    fn track_draws_one_track_and_tabulates_its_epochs() {
        let dir = temp_dir("track");
        let file = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../examples/track.toml");
        let out = isac(&["track", file.to_str().unwrap(), "--trial", "1", "--out", dir.to_str().unwrap()]);
        assert!(out.status.success(), "{}", stderr(&out));
        let svg = read(&dir, "track-seed1-trial1.svg");
        for caption in ["deployment", "around the track", "error over time"] {
            assert!(svg.contains(caption), "no `{caption}` panel");
        }
        assert!(std::fs::read(dir.join("track-seed1-trial1.png")).unwrap().starts_with(b"\x89PNG"));
        let csv = read(&dir, "track-seed1-trial1.csv");
        let mut lines = csv.lines();
        let header: Vec<&str> = lines.next().unwrap().split(',').collect();
        let col = |name: &str| header.iter().position(|h| *h == name).unwrap();
        let rows: Vec<Vec<String>> = lines.map(|l| l.split(',').map(str::to_string).collect()).collect();
        assert_eq!(rows.len(), 100);
        let f = |r: &Vec<String>, name: &str| r[col(name)].parse::<f64>().unwrap();
        let mut sum = 0.0;
        for (e, r) in rows.iter().enumerate() {
            let d = (f(r, "estimate_x_m") - f(r, "true_x_m")).hypot(f(r, "estimate_y_m") - f(r, "true_y_m"));
            assert!((d - f(r, "error_m")).abs() <= 1e-12 * d.max(1e-9), "epoch {e}");
            assert_eq!(r[col("judged")], (e >= 10).to_string());
            assert!(f(r, "pcrb_m") > 0.0);
            if e >= 10 {
                sum += f(r, "error_m").powi(2);
            }
        }
        let json: serde_json::Value = serde_json::from_str(&read(&dir, "track-seed1-trial1.json")).unwrap();
        let rmse = (sum / 90.0).sqrt();
        assert!((json["rmse_m"].as_f64().unwrap() - rmse).abs() <= 1e-12 * rmse);
        // a static single localization is not a track
        let cfg = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../configs/fig3.toml");
        let out = isac(&["track", cfg.to_str().unwrap(), "--out", dir.to_str().unwrap()]);
        assert_eq!(out.status.code(), Some(2), "{}", stderr(&out));
        assert!(stderr(&out).contains("not a track"), "{}", stderr(&out));
    }

    #[test]
    fn bench_select_agrees_and_reports_a_speed_up() {
        let out = isac(&["bench-select", "--n", "30", "--k", "3", "--trials", "20"]);
        assert!(out.status.success(), "{}", stderr(&out));
        let stdout = String::from_utf8_lossy(&out.stdout);
        assert!(stdout.contains("identical selections: 20 of 20"), "{stdout}");
        assert!(stdout.contains("speed-up"));
    }
}

mod finite_outputs {
    use super::*;

    /// The cells of a CSV line (fields in quotes may hold commas).
    fn cells(line: &str) -> Vec<String> {
        let (mut out, mut cell, mut quoted) = (Vec::new(), String::new(), false);
        for ch in line.chars() {
            match ch {
                '"' => quoted = !quoted,
                ',' if !quoted => out.push(std::mem::take(&mut cell)),
                c => cell.push(c),
            }
        }
        out.push(cell);
        out
    }

    /// The CSV cells and JSON numbers of every file in `dir` (recursively) that are not finite:
    /// (file, line, cell).
    fn non_finite(dir: &Path) -> Vec<(PathBuf, usize, String)> {
        let mut found = Vec::new();
        let mut stack = vec![dir.to_path_buf()];
        while let Some(d) = stack.pop() {
            for entry in std::fs::read_dir(&d).unwrap() {
                let path = entry.unwrap().path();
                if path.is_dir() {
                    stack.push(path);
                    continue;
                }
                let ext = path.extension().and_then(|e| e.to_str()).unwrap_or_default().to_string();
                if ext != "csv" && ext != "json" {
                    continue;
                }
                let text = std::fs::read_to_string(&path).unwrap();
                for (i, line) in text.lines().enumerate() {
                    let bad: Vec<String> = if ext == "csv" {
                        cells(line)
                            .into_iter()
                            .filter(|c| c.parse::<f64>().is_ok_and(|x| !x.is_finite()))
                            .collect()
                    } else {
                        ["NaN", "Infinity", ": inf", ": -inf"]
                            .iter()
                            .filter(|t| line.contains(*t))
                            .map(|t| t.to_string())
                            .collect()
                    };
                    found.extend(bad.into_iter().map(|c| (path.clone(), i + 1, c)));
                }
            }
        }
        found
    }

    /// Every shipped experiment (configs/) and example (examples/) run at a trial or two, and
    /// one track drawn: no table, sidecar or per-epoch CSV holds a NaN or an infinity.
    #[test]
    fn every_shipped_config_and_example_writes_finite_numbers() {
        let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
        let dir = temp_dir("finite");
        let mut files: Vec<PathBuf> = ["configs", "examples"]
            .iter()
            .flat_map(|sub| std::fs::read_dir(root.join(sub)).unwrap().map(|e| e.unwrap().path()))
            .filter(|p| p.extension().is_some_and(|e| e == "toml"))
            .collect();
        files.sort();
        assert!(files.len() >= 14, "{files:?}");
        for file in &files {
            let stem = file.file_stem().unwrap().to_str().unwrap();
            let out_dir = dir.join(stem);
            // the factory and multipath studies have hundreds of costly points: one trial each
            let trials = if ["factory", "multipath"].contains(&stem) { "1" } else { "2" };
            let out = isac(&[
                "run",
                file.to_str().unwrap(),
                "--trials",
                trials,
                "--out",
                out_dir.to_str().unwrap(),
            ]);
            assert!(out.status.success(), "{}: {}", file.display(), stderr(&out));
        }
        let track = root.join("examples/track.toml");
        let out = isac(&[
            "track",
            track.to_str().unwrap(),
            "--trial",
            "0",
            "--out",
            dir.join("track").to_str().unwrap(),
        ]);
        assert!(out.status.success(), "{}", stderr(&out));
        let found = non_finite(&dir);
        assert!(found.is_empty(), "non-finite numbers: {found:?}");
        let _ = std::fs::remove_dir_all(&dir);
    }

    /// The scan finds what it is meant to find.
    #[test]
    fn the_scan_finds_a_non_finite_cell() {
        let dir = temp_dir("finite-scan");
        std::fs::write(dir.join("t.csv"), "a,b,c\n1,\"x, y\",inf\n2,NaN,3\n").unwrap();
        std::fs::write(dir.join("t.json"), "{\"a\": NaN}\n").unwrap();
        let found: Vec<String> = non_finite(&dir).into_iter().map(|(_, l, c)| format!("{l}:{c}")).collect();
        assert_eq!(found.len(), 3, "{found:?}");
        let _ = std::fs::remove_dir_all(&dir);
    }
}
