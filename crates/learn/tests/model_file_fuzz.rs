//! Fuzzing the model loader with proptest: arbitrary bytes, and a real
//! model.json with bytes changed, inserted, deleted or cut off. Whatever
//! arrives, `ModelFile::from_bytes` answers (never panics, never allocates
//! without bound: the file is at most 64 MiB before it is parsed), and a
//! changed file is refused. `PROPTEST_CASES=N` runs it longer (the closing
//! note of the security issue records a long run).

use blimp_learn::gp_q::{FitMode, GpQ, GpQConfig, ModelFile};
use blimp_learn::mc::QFunction as _;
use blimp_learn::returns::Return;
use blimp_learn::LearnConfig;
use proptest::prelude::*;

fn model_bytes() -> Vec<u8> {
    let learn = LearnConfig::default();
    let mut q = GpQ::new(GpQConfig::default(), FitMode::Deterministic, &learn).expect("q");
    for k in 0..8 {
        let x = f64::from(k);
        q.update(&Return {
            state: [0.2 * x - 0.8, 0.03 * x - 0.1],
            action: 0.1 * x - 0.4,
            previous_action: 0.0,
            value: -0.3 * x,
            t_s: x,
            bootstrap: None,
        });
    }
    let dir = tempfile::tempdir().expect("temporary folder");
    let path = dir.path().join("model.json");
    ModelFile::of(&q, &learn).save(&path).expect("saved");
    std::fs::read(path).expect("read")
}

#[derive(Debug, Clone)]
enum Edit {
    Set(prop::sample::Index, u8),
    Insert(prop::sample::Index, u8),
    Delete(prop::sample::Index),
    Cut(prop::sample::Index),
}

fn edit() -> impl Strategy<Value = Edit> {
    prop_oneof![
        (any::<prop::sample::Index>(), any::<u8>()).prop_map(|(i, b)| Edit::Set(i, b)),
        (any::<prop::sample::Index>(), any::<u8>()).prop_map(|(i, b)| Edit::Insert(i, b)),
        any::<prop::sample::Index>().prop_map(Edit::Delete),
        any::<prop::sample::Index>().prop_map(Edit::Cut),
    ]
}

proptest! {
    #[test]
    fn arbitrary_bytes_are_answered(bytes in proptest::collection::vec(any::<u8>(), 0..4096)) {
        let _ = ModelFile::from_bytes(&bytes, "fuzz.json");
    }

    #[test]
    fn an_edited_model_is_refused(edits in proptest::collection::vec(edit(), 1..6)) {
        let good = model_bytes();
        let mut bytes = good.clone();
        for e in &edits {
            match e {
                Edit::Set(i, b) => { let i = i.index(bytes.len().max(1)); if i < bytes.len() { bytes[i] = *b; } }
                Edit::Insert(i, b) => { let i = i.index(bytes.len() + 1); bytes.insert(i, *b); }
                Edit::Delete(i) => { if !bytes.is_empty() { let i = i.index(bytes.len()); bytes.remove(i); } }
                Edit::Cut(i) => { let i = i.index(bytes.len().max(1)); bytes.truncate(i); }
            }
        }
        let answer = ModelFile::from_bytes(&bytes, "fuzz.json");
        if bytes == good {
            prop_assert!(answer.is_ok());
        } else {
            prop_assert!(answer.is_err(), "an edited model loaded: {:?}", edits);
        }
    }
}
