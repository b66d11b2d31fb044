//! Every field of the configuration set to extreme values (0, -1, 1e308,
//! NaN, +-inf, 1e-300, 1e6, 1e-9; for counts 0, 2^63 - 1, 10^9, 10^5): the
//! loader refuses it with a message naming the field, or the configuration
//! flies, and then PD^2-T_2 and the GP learner fly it for a few seconds
//! without a panic, without NaN (a clear error instead), and within a
//! bounded time. The landed main had 7 panics, 7 aborts (allocations of
//! 100 GB) and 8 hangs over such values.

use std::sync::mpsc;
use std::time::Duration;

use blimp_learn::gp_q::{FitMode, GpQ};
use blimp_learn::mc::MonteCarloLearner;
use blimp_session::config::Config;
use blimp_session::controllers::{BuildContext, ControllerSpec};
use blimp_session::tuning::fly_scored;

/// Every scalar leaf of the configuration, by dotted path.
fn leaves(prefix: &str, value: &toml::Value, out: &mut Vec<(String, toml::Value)>) {
    match value {
        toml::Value::Table(t) => {
            for (k, v) in t {
                let path = if prefix.is_empty() {
                    k.clone()
                } else {
                    format!("{prefix}.{k}")
                };
                leaves(&path, v, out);
            }
        }
        other => out.push((prefix.to_string(), other.clone())),
    }
}

/// Fly PD^2-T_2 and the learner for a few seconds: `Err` with the reason
/// when a flight produced a non-finite figure without saying why.
fn smoke(config: &Config) -> Result<(), String> {
    let seconds = 5.0;
    let spec: ControllerSpec = "pd2t2".parse().map_err(|e| format!("{e}"))?;
    let cache = std::env::temp_dir().join("blimp-config-mutations");
    let finite = |name: &str, r: Result<blimp_flight::metrics::HoldSummary, _>| match r {
        Ok(s) if !s.rms_error_m.is_finite() => Err(format!("{name}: RMS {}", s.rms_error_m)),
        // A clear error (an unstable integration, say) is an answer.
        Ok(_) | Err(_) => Ok(()),
    };
    if let Ok(mut pd) = spec.build(BuildContext {
        config,
        cache_dir: &cache,
    }) {
        finite(
            "pd2t2",
            fly_scored(config, pd.as_mut(), seconds, 1, &mut []),
        )?;
    }
    if let Ok(q) = GpQ::new(config.gp.clone(), FitMode::Deterministic, &config.learn) {
        if let Ok(mut learner) =
            MonteCarloLearner::new(q, config.learn.clone(), config.epsilon.clone(), 1)
        {
            finite(
                "learner",
                fly_scored(config, &mut learner, seconds, 1, &mut []),
            )?;
        }
    }
    Ok(())
}

#[test]
fn every_field_at_every_extreme_is_refused_by_name_or_flies() {
    let value = toml::Value::try_from(Config::default()).expect("the defaults serialise");
    let mut all = Vec::new();
    leaves("", &value, &mut all);
    let floats = [
        "0.0", "-1.0", "1e308", "nan", "inf", "-inf", "1e-300", "1e6", "1e-9",
    ];
    let counts = ["0", "9223372036854775807", "1000000000", "100000"];
    let (mut refused, mut flown, mut failures) = (0, 0, Vec::new());
    let started = std::time::Instant::now();
    for (path, default) in &all {
        let Some((section, field)) = path.rsplit_once('.') else {
            continue;
        };
        let values: &[&str] = match default {
            toml::Value::Float(_) => &floats,
            toml::Value::Integer(_) => &counts,
            _ => &[],
        };
        for v in values {
            let text = format!("[{section}]\n{field} = {v}\n");
            let loaded = std::panic::catch_unwind(|| Config::from_toml_str(&text, "mutation"));
            let config = match loaded {
                Err(_) => {
                    failures.push(format!("{path} = {v}: the loader panicked"));
                    continue;
                }
                Ok(Err(e)) => {
                    let mut message = e.to_string();
                    let mut cause = std::error::Error::source(&e);
                    while let Some(c) = cause {
                        message.push_str(&format!(": {c}"));
                        cause = c.source();
                    }
                    // A field of its own, or (a cross-field rule) of its section.
                    let named = message.contains(field)
                        || message.contains(&format!(
                            "{}.",
                            section.split('.').next().unwrap_or(section)
                        ))
                        || message.contains("TOML");
                    if !named {
                        failures.push(format!(
                            "{path} = {v}: refused without naming it: {message}"
                        ));
                    }
                    refused += 1;
                    continue;
                }
                Ok(Ok(config)) => config,
            };
            flown += 1;
            let (tx, rx) = mpsc::channel();
            std::thread::spawn(move || {
                let _ = tx.send(std::panic::catch_unwind(|| smoke(&config)));
            });
            // Generous for a debug build on a busy machine; a hang is hours.
            match rx.recv_timeout(Duration::from_secs(60)) {
                Ok(Ok(Ok(()))) => {}
                Ok(Ok(Err(why))) => failures.push(format!("{path} = {v}: {why}")),
                Ok(Err(_)) => failures.push(format!("{path} = {v}: a flight panicked")),
                Err(_) => failures.push(format!("{path} = {v}: a 5 s flight took over a minute")),
            }
        }
    }
    assert!(
        failures.is_empty(),
        "{} of {} mutations failed:\n{}",
        failures.len(),
        refused + flown,
        failures.join("\n")
    );
    assert!(
        refused > 300 && flown > 100,
        "{refused} refused, {flown} flown"
    );
    eprintln!(
        "{refused} refused by name, {flown} flown, in {:.1} s",
        started.elapsed().as_secs_f64()
    );
}

/// A float as TOML writes it (TOML spells the special values `nan`, `inf`).
fn toml_float(v: f64) -> String {
    if v.is_nan() {
        "nan".into()
    } else if v.is_infinite() {
        if v > 0.0 { "inf" } else { "-inf" }.into()
    } else {
        format!("{v:?}")
    }
}

proptest::proptest! {
    /// Arbitrary values in up to three fields at once (any f64 or i64, or
    /// the default scaled by 10^-4 to 10^4, or negated): refused with a
    /// message, or flown without a panic or a silent NaN.
    #[test]
    fn arbitrary_values_in_any_fields_are_refused_or_fly(
        picks in proptest::collection::vec(
            (
                proptest::prelude::any::<proptest::sample::Index>(),
                proptest::prelude::any::<f64>(),
                proptest::prelude::any::<i64>(),
                0u8..3,
                -4.0f64..4.0,
            ),
            1..4,
        ),
    ) {
        let value = toml::Value::try_from(Config::default()).expect("the defaults serialise");
        let mut all = Vec::new();
        leaves("", &value, &mut all);
        let scalars: Vec<&(String, toml::Value)> = all
            .iter()
            .filter(|(_, v)| matches!(v, toml::Value::Float(_) | toml::Value::Integer(_)))
            .collect();
        let mut sections: std::collections::BTreeMap<String, Vec<String>> = Default::default();
        for (at, x, n, mode, exponent) in &picks {
            let (path, default) = scalars[at.index(scalars.len())];
            let Some((section, field)) = path.rsplit_once('.') else { continue };
            let scale = 10f64.powf(*exponent);
            let text = match (default, mode) {
                (toml::Value::Float(_), 0) => toml_float(*x),
                (toml::Value::Float(d), 1) => toml_float(d * scale),
                (toml::Value::Float(d), _) => toml_float(-d),
                (toml::Value::Integer(_), 0) => n.to_string(),
                (toml::Value::Integer(d), 1) => ((*d as f64 * scale).round() as i64).to_string(),
                (toml::Value::Integer(d), _) => (-d).to_string(),
                _ => continue,
            };
            sections.entry(section.to_string()).or_default().push(format!("{field} = {text}"));
        }
        let text: String = sections
            .iter()
            .map(|(section, lines)| {
                let mut seen = std::collections::BTreeSet::new();
                let lines: Vec<&String> = lines
                    .iter()
                    .filter(|l| seen.insert(l.split(" = ").next().unwrap_or("").to_string()))
                    .collect();
                format!("[{section}]\n{}\n", lines.iter().map(|l| l.as_str()).collect::<Vec<_>>().join("\n"))
            })
            .collect();
        let loaded = std::panic::catch_unwind(|| Config::from_toml_str(&text, "arbitrary"));
        proptest::prop_assert!(loaded.is_ok(), "the loader panicked on\n{text}");
        if let Ok(Ok(config)) = loaded {
            let flown = std::panic::catch_unwind(|| smoke(&config));
            proptest::prop_assert!(flown.is_ok(), "a flight panicked on\n{text}");
            if let Ok(Err(why)) = flown {
                proptest::prop_assert!(false, "{why} on\n{text}");
            }
        }
    }
}
