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

    #[test]
    fn thread_count_does_not_change_any_number() {
        let one = temp_dir("t1");
        let two = temp_dir("t2");
        for (dir, threads) in [(&one, "1"), (&two, "2")] {
            let out = isac(&[
                "reproduce",
                "fig3",
                "--trials",
                "150",
                "--threads",
                threads,
                "--out",
                dir.to_str().unwrap(),
            ]);
            assert!(out.status.success(), "{}", stderr(&out));
        }
        assert_eq!(read(&one, "fig3.csv"), read(&two, "fig3.csv"));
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

    #[test]
    fn bad_arguments_are_usage_errors() {
        let dir = temp_dir("args");
        let out = isac(&["reproduce", "fig3", "--trials", "0", "--out", dir.to_str().unwrap()]);
        assert_rejected(&out, "--trials");
        let out = isac(&["run", "/nonexistent/exp.toml"]);
        assert_rejected(&out, "/nonexistent/exp.toml");
        let out = isac(&["reproduce", "fig9"]);
        assert_eq!(out.status.code(), Some(2));
    }
}
