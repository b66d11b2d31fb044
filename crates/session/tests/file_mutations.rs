//! model.json and checkpoint.json with values no learner writes, sealed
//! again with a recomputed digest (anyone can compute a SHA-256) and
//! downgraded to version 1 (no digest): every one is refused with a message
//! naming the field. And every numeric value of the files set to an
//! extreme, either way: no panic, and what loads flies without NaN.
//!
//! What broke before: a target of 1e308, variances and length-scales of
//! 1e308 or 1e-308, a store budget of 1 over 109 samples, duplicate ids,
//! a merge or safety distance of 1e308, learning_s of 1e308 and returns of
//! 2^64-1 all loaded, and a GP target of 1e308 flew (RMS 1.48 m vs 0.57 m).

use std::path::Path;

use blimp_core::error_chain as message;
use blimp_learn::files::{with_digest, DIGEST_FIELD};
use blimp_learn::gp_q::{FitMode, ModelFile, MODEL_VERSION_UNCHECKED};
use blimp_session::checkpoint::{Checkpoint, CHECKPOINT_VERSION_UNCHECKED};
use blimp_session::config::Config;
use blimp_session::tuning::fly_scored;
use serde_json::Value;

/// A model learned for 90 s (its hyperparameters fitted, its samples real).
fn learned_model() -> ModelFile {
    let config = Config::default();
    let mut learner = config
        .learner(3, FitMode::Deterministic)
        .expect("the default learner");
    fly_scored(&config, &mut learner, 90.0, 3, &mut []).expect("flies");
    ModelFile::of(learner.q(), learner.config())
}

/// `value` at a JSON path such as `gp.targets.0`.
fn at<'a>(value: &'a mut Value, path: &str) -> &'a mut Value {
    path.split('.')
        .fold(value, |v, key| match key.parse::<usize>() {
            Ok(k) => &mut v[k],
            Err(_) => &mut v[key],
        })
}

/// The file's text with its digest recomputed, and as version 1 without one.
fn sealed_and_downgraded(value: &Value, version_one: u32) -> [Vec<u8>; 2] {
    let mut plain = value.clone();
    if let Some(o) = plain.as_object_mut() {
        o.remove(DIGEST_FIELD);
    }
    let sealed = with_digest(&plain);
    let mut old = plain.clone();
    old["version"] = version_one.into();
    [sealed, serde_json::to_vec(&old).expect("json")]
}

/// The mutations no learner writes, each with the word the refusal must
/// contain (the field's name).
fn invalid_model_mutations(model: &Value) -> Vec<(String, Value, &'static str)> {
    let first_id = model["gp"]["ids"][0].clone();
    let big = Value::from(1e308);
    let tiny = Value::from(1e-308);
    vec![
        ("gp.targets.0".into(), big.clone(), "targets"),
        ("gp.targets.0".into(), Value::from(-1e308), "targets"),
        (
            "gp.hyperparameters.kernel.signal_variance".into(),
            big.clone(),
            "signal_variance",
        ),
        (
            "gp.hyperparameters.kernel.signal_variance".into(),
            tiny.clone(),
            "signal_variance",
        ),
        (
            "gp.hyperparameters.noise_variance".into(),
            big.clone(),
            "noise_variance",
        ),
        (
            "gp.hyperparameters.noise_variance".into(),
            tiny.clone(),
            "noise_variance",
        ),
        (
            "gp.hyperparameters.kernel.length_scales.0".into(),
            big.clone(),
            "length_scales",
        ),
        (
            "gp.hyperparameters.kernel.length_scales.2".into(),
            tiny.clone(),
            "length_scales",
        ),
        ("gp.hyperparameters.mean".into(), big.clone(), "mean"),
        ("gp.inputs.0".into(), big.clone(), "inputs"),
        ("gp.inputs.1".into(), Value::from(-1e308), "inputs"),
        ("gp.inputs.3".into(), Value::from(5.0), "inputs"),
        (
            "gp.counts.0".into(),
            Value::from(4_294_967_295u64),
            "counts",
        ),
        ("gp.store.budget".into(), Value::from(1), "budget"),
        (
            "gp.store.merge_distance".into(),
            big.clone(),
            "merge_distance",
        ),
        ("gp_q.merge_distance".into(), big.clone(), "merge_distance"),
        (
            "learn.safety_distance_m".into(),
            big.clone(),
            "safety_distance_m",
        ),
        ("gp.ids.1".into(), first_id, "ids"),
        ("gp.stamps.0".into(), Value::from(u64::MAX), "stamps"),
        (
            "gp.tuning.noise.Fitted.upper".into(),
            big.clone(),
            "noise_variance",
        ),
    ]
}

#[test]
fn every_invalid_model_value_is_refused_by_name_sealed_or_not() {
    let model = learned_model();
    let value = serde_json::to_value(&model).expect("json");
    // The file as written loads, and so do both of its re-sealed forms.
    for bytes in sealed_and_downgraded(&value, MODEL_VERSION_UNCHECKED) {
        ModelFile::from_bytes(&bytes, "m.json").expect("a learned model loads");
    }
    assert_refused_by_name(
        &value,
        invalid_model_mutations(&value),
        MODEL_VERSION_UNCHECKED,
        |bytes| {
            ModelFile::from_bytes(bytes, "m.json")
                .map(|_| ())
                .map_err(|e| message(&e))
        },
    );
}

/// Each mutation of `value`, sealed and downgraded to `version_one`, is
/// refused by `load` with a message naming its field.
fn assert_refused_by_name(
    value: &Value,
    mutations: Vec<(String, Value, &'static str)>,
    version_one: u32,
    load: impl Fn(&[u8]) -> Result<(), String>,
) {
    for (path, new, field) in mutations {
        let mut mutated = value.clone();
        *at(&mut mutated, &path) = new.clone();
        for bytes in sealed_and_downgraded(&mutated, version_one) {
            let text = load(&bytes)
                .err()
                .unwrap_or_else(|| panic!("{path} = {new} loaded"));
            assert!(
                text.contains(field),
                "{path} = {new}: `{text}` does not name {field}"
            );
        }
    }
}

#[test]
fn every_invalid_checkpoint_value_is_refused_by_name_sealed_or_not() {
    let model = learned_model();
    let checkpoint =
        Checkpoint::of_learned_model(model, 90.0, 3, Config::default().epsilon.clone());
    let value = serde_json::to_value(&checkpoint).expect("json");
    let dir = Path::new("checkpoint.json");
    for bytes in sealed_and_downgraded(&value, CHECKPOINT_VERSION_UNCHECKED) {
        Checkpoint::from_bytes(&bytes, dir).expect("a checkpoint as written loads");
    }
    let mut mutations: Vec<(String, Value, &'static str)> = vec![
        ("learning_s".into(), Value::from(1e308), "learning_s"),
        ("learning_s".into(), Value::from(-1.0), "learning_s"),
        ("returns".into(), Value::from(u64::MAX), "returns"),
        ("model.version".into(), Value::from(99), "version 99"),
        (
            "model.format".into(),
            Value::from("something else"),
            "something else",
        ),
    ];
    for (path, new, field) in invalid_model_mutations(&value["model"]) {
        mutations.push((format!("model.{path}"), new, field));
    }
    assert_refused_by_name(&value, mutations, CHECKPOINT_VERSION_UNCHECKED, |bytes| {
        Checkpoint::from_bytes(bytes, dir)
            .map(|_| ())
            .map_err(|e| message(&e))
    });
    // A seed at the top of the range resumes without overflowing.
    let mut top = value.clone();
    top["seed"] = Value::from(u64::MAX);
    top["returns"] = Value::from(100);
    let [bytes, _] = sealed_and_downgraded(&top, CHECKPOINT_VERSION_UNCHECKED);
    let resumed = Checkpoint::from_bytes(&bytes, dir).expect("loads");
    resumed
        .learner(Path::new("."), FitMode::Deterministic)
        .expect("a learner");
}

/// Every number in the file, by path (arrays: their first and last element).
fn numbers(prefix: &str, value: &Value, out: &mut Vec<String>) {
    match value {
        Value::Object(o) => {
            for (k, v) in o {
                let path = if prefix.is_empty() {
                    k.clone()
                } else {
                    format!("{prefix}.{k}")
                };
                numbers(&path, v, out);
            }
        }
        Value::Array(a) if !a.is_empty() => {
            let mut picks = vec![0, a.len() - 1];
            picks.dedup();
            for k in picks {
                numbers(&format!("{prefix}.{k}"), &a[k], out);
            }
        }
        Value::Number(_) => out.push(prefix.to_string()),
        _ => {}
    }
}

#[test]
fn every_number_at_an_extreme_is_refused_or_flies_without_nan() {
    let model = learned_model();
    let value = serde_json::to_value(&model).expect("json");
    let mut paths = Vec::new();
    numbers("", &value, &mut paths);
    assert!(paths.len() > 40, "{} numbers", paths.len());
    let config = Config::default();
    let extremes = [
        Value::from(1e308),
        Value::from(-1e308),
        Value::from(1e-308),
        Value::from(0),
        Value::from(-1),
        Value::from(u64::MAX),
    ];
    let (mut refused, mut flown) = (0, 0);
    for path in &paths {
        for new in &extremes {
            let mut mutated = value.clone();
            *at(&mut mutated, path) = new.clone();
            let [bytes, _] = sealed_and_downgraded(&mutated, MODEL_VERSION_UNCHECKED);
            match ModelFile::from_bytes(&bytes, "m.json") {
                Err(_) => refused += 1,
                Ok((file, q)) => {
                    flown += 1;
                    let Ok(mut frozen) =
                        blimp_session::learner::frozen(file, q, config.epsilon.clone())
                    else {
                        continue;
                    };
                    if let Ok(summary) = fly_scored(&config, &mut frozen, 5.0, 1, &mut []) {
                        assert!(
                            summary.rms_error_m.is_finite(),
                            "{path} = {new} flies to NaN"
                        );
                    }
                }
            }
        }
    }
    assert!(refused > 0 && flown > 0, "{refused} refused, {flown} flown");
}

proptest::proptest! {
    #![proptest_config(proptest::prelude::ProptestConfig { cases: 256, ..Default::default() })]

    /// Whatever bytes a model, a checkpoint or a signing state file holds
    /// (random, or a real file with bytes spliced in), loading it never
    /// panics: it loads or says why not.
    #[test]
    fn any_bytes_load_or_are_refused_without_a_panic(
        noise in proptest::collection::vec(proptest::prelude::any::<u8>(), 0..400),
        at in proptest::prelude::any::<proptest::sample::Index>(),
        keep in proptest::prelude::any::<bool>(),
    ) {
        let real = small_model_bytes();
        let spliced = if keep {
            let i = at.index(real.len());
            let mut b = real[..i].to_vec();
            b.extend_from_slice(&noise);
            b.extend_from_slice(&real[i..]);
            b
        } else {
            noise.clone()
        };
        let _ = ModelFile::from_bytes(&spliced, "m.json");
        let _ = Checkpoint::from_bytes(&spliced, Path::new("checkpoint.json"));
        let dir = tempfile::tempdir().expect("a folder");
        let state = dir.path().join("k.mavlink-timestamps");
        std::fs::write(&state, &spliced).expect("write");
        let _ = blimp_link::mav::replay::ReplayGuard::load(&state);
    }
}

/// A model file as written, with a few samples (cheap enough per case).
fn small_model_bytes() -> Vec<u8> {
    use std::sync::OnceLock;
    static BYTES: OnceLock<Vec<u8>> = OnceLock::new();
    BYTES
        .get_or_init(|| {
            let config = Config::default();
            let mut learner = config
                .learner(5, FitMode::Deterministic)
                .expect("the default learner");
            fly_scored(&config, &mut learner, 10.0, 5, &mut []).expect("flies");
            let value =
                serde_json::to_value(ModelFile::of(learner.q(), learner.config())).expect("json");
            with_digest(&value)
        })
        .clone()
}
