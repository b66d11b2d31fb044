//! `blimp identify`: an excitation flight over the link to a served variant
//! blimp, fitted, written as a configuration that loads and flies; and the
//! refusals of what cannot be fitted, each naming what is wrong.

mod common;

use std::path::Path;

use common::{blimp, fly_over, free_port, fresh_dir, sim_server, write_key};

fn text(output: &std::process::Output) -> String {
    format!(
        "{}{}",
        String::from_utf8_lossy(&output.stdout),
        String::from_utf8_lossy(&output.stderr)
    )
}

fn path(p: &Path) -> &str {
    p.to_str().expect("utf-8")
}

#[test]
fn an_excitation_flight_over_the_link_identifies_the_served_blimp() {
    let dir = fresh_dir("identify-link");
    let key = write_key(&dir);
    let port = free_port();
    let served = "preset:small-light";
    // At 5 times real time: at 20, a few milliseconds of the host's jitter
    // became 0.1-0.5 s of simulated delay between a command and the served
    // motors (measured from the server's log), which no real link has.
    let speed = "5";
    let mut server = sim_server(
        port,
        speed,
        &dir.join("truth.csv"),
        "400",
        &key,
        &["--config", served],
    );
    // Two excitation flights, one after the other, to the one served blimp.
    let mut flights = Vec::new();
    for k in 0..2 {
        let flight = dir.join(format!("excite-{k}"));
        let out = fly_over(
            &format!("udp://127.0.0.1:{port}"),
            speed,
            &flight,
            &dir.join("cache"),
            &key,
            &[
                "--controller",
                "excite",
                "--seconds",
                "160",
                "--seed",
                &k.to_string(),
            ],
        );
        assert!(out.status.success(), "{}", text(&out));
        flights.push(flight);
    }
    let _ = server.kill();
    let _ = server.wait();
    let identified = dir.join("small.toml");
    let out = blimp(&[
        "identify",
        path(&flights[0]),
        path(&flights[1]),
        "--out",
        path(&identified),
        "--truth",
        served,
        "--json",
    ]);
    assert!(out.status.success(), "{}", text(&out));
    let report: serde_json::Value = serde_json::from_slice(&out.stdout).expect("json report");
    assert_eq!(report["format"], "blimp-rl identify summary");
    let quantity = |name: &str| {
        report["quantities"]
            .as_array()
            .expect("quantities")
            .iter()
            .find(|q| q["quantity"] == name)
            .unwrap_or_else(|| panic!("{name} in {report}"))
            .clone()
    };
    // Not told which blimp it is, the fit finds the small hull's quick
    // motors and its thrust per mass, far from the default's.
    for name in ["full thrust / mass", "drag at 0.3 m/s / mass"] {
        let q = quantity(name);
        let error = q["error"].as_f64().expect("an error against the truth");
        assert!(error.abs() <= 0.2, "{name}: {q}");
    }
    // The gust's strength is known only as well as the one draught the
    // flights met lets it be (about 7% at one sigma here): within three of
    // the fit's own standard deviations, and nearer than the default's.
    let gust = quantity("gust force / mass");
    let estimate = report["estimates"]
        .as_array()
        .expect("estimates")
        .iter()
        .find(|e| e["key"] == "sim.gust.force_std_n")
        .expect("the gust force's estimate")
        .clone();
    let relative_std =
        estimate["std"].as_f64().expect("a bound") / estimate["value"].as_f64().expect("a value");
    let error = gust["error"].as_f64().expect("an error against the truth");
    assert!(error.abs() <= 3.0 * relative_std, "{gust} {estimate}");
    let base_error =
        gust["base"].as_f64().expect("base") / gust["truth"].as_f64().expect("truth") - 1.0;
    assert!(error.abs() < base_error.abs(), "{gust}");
    // The lag (0.15 s, the default's 0.3 s) trades against the link's
    // latency; it still comes out nearer the truth than the start.
    let lag = quantity("motor lag");
    let (found, truth, base) = (
        lag["identified"].as_f64(),
        lag["truth"].as_f64(),
        lag["base"].as_f64(),
    );
    let (found, truth, base) = (found.expect("lag"), truth.expect("lag"), base.expect("lag"));
    assert!((found - truth).abs() < (base - truth).abs(), "{lag}");
    // The file loads as a configuration and flies.
    let out = blimp(&[
        "eval",
        "--controller",
        "pd2t2",
        "--seconds",
        "30",
        "--seeds",
        "1",
        "--config",
        path(&identified),
        "--plant",
        served,
    ]);
    assert!(out.status.success(), "{}", text(&out));
    let written = std::fs::read_to_string(&identified).expect("the config");
    assert!(
        written.contains("lag_s = ") && written.contains("# identified, +- "),
        "{written}"
    );
    assert!(dir.join("small.identify/identify.png").is_file());
    assert!(dir.join("small.identify/summary.json").is_file());
    // Written once; again only with --force.
    let again = blimp(&["identify", path(&flights[0]), "--out", path(&identified)]);
    assert_eq!(again.status.code(), Some(64), "{}", text(&again));
}

#[test]
fn what_cannot_be_fitted_is_refused_with_what_is_wrong() {
    let dir = fresh_dir("identify-refusals");
    let empty = dir.join("empty");
    std::fs::create_dir_all(&empty).expect("dir");
    let short = dir.join("short");
    let out = blimp(&[
        "sim",
        "--controller",
        "excite",
        "--seconds",
        "40",
        "--out",
        path(&short),
    ]);
    assert!(out.status.success(), "{}", text(&out));
    let hover = dir.join("hover");
    let out = blimp(&[
        "sim",
        "--controller",
        "constant:0.3",
        "--seconds",
        "120",
        "--out",
        path(&hover),
    ]);
    assert!(out.status.success(), "{}", text(&out));
    let newer = dir.join("newer");
    std::fs::create_dir_all(&newer).expect("dir");
    for name in ["trace.csv", "config.toml"] {
        std::fs::copy(short.join(name), newer.join(name)).expect("copy");
    }
    std::fs::write(
        newer.join("summary.json"),
        r#"{"format": "blimp-rl sim summary", "version": 99}"#,
    )
    .expect("write");
    let renamed = dir.join("renamed");
    std::fs::create_dir_all(&renamed).expect("dir");
    let trace = std::fs::read_to_string(short.join("trace.csv")).expect("trace");
    std::fs::write(renamed.join("trace.csv"), trace.replacen("t_s", "time", 1)).expect("write");
    let cases: [(&Path, i32, &str); 6] = [
        (&dir.join("nowhere"), 66, "no such folder"),
        (&empty, 66, "no readings"),
        (&short, 65, "too short"),
        (&hover, 65, "reverse thrust ratio"),
        (&newer, 65, "version 99"),
        (&renamed, 65, "another format version"),
    ];
    for (run, code, says) in cases {
        let target = dir.join("x.toml");
        let out = blimp(&["identify", path(run), "--out", path(&target)]);
        assert_eq!(
            out.status.code(),
            Some(code),
            "{}: {}",
            run.display(),
            text(&out)
        );
        assert!(
            text(&out).contains(says),
            "{}: {}",
            run.display(),
            text(&out)
        );
        assert!(!target.exists(), "{} left a file", run.display());
    }
}
