//! The DP baseline: Bellman equation, refinement, sense, cache.

use blimp_baseline::{policy_error, DpConfig, DpKey, DpPolicy};
use blimp_learn::LearnConfig;
use blimp_sim::SimConfig;

fn key(dp: DpConfig) -> DpKey {
    DpKey::new(SimConfig::default(), 2.0, LearnConfig::default(), dp)
}

#[test]
fn dp_satisfies_bellman_and_makes_physical_sense() {
    let start = std::time::Instant::now();
    let policy = DpPolicy::solve(key(DpConfig::default())).expect("converges");
    let (sweeps, change) = policy.convergence();
    eprintln!(
        "solved in {:?}, {sweeps} sweeps, last change {change:e}",
        start.elapsed()
    );
    let tolerance = policy.key().dp.tolerance;
    let residual = policy.bellman_residual();
    // After the last sweep changed values by at most tol, one more backup
    // changes them by at most gamma * tol.
    assert!(
        residual <= tolerance,
        "Bellman residual {residual:e} > {tolerance:e}"
    );
    // Far below the target: climb; far above: descend; the safety rule holds.
    assert!(policy.action_dv(-1.8, 0.0) > 0.3);
    assert!(policy.action_dv(1.8, 0.0) < 0.0);
    for d in [-1.9, -1.6, 1.6, 2.1] {
        for v in [-0.3, 0.0, 0.3] {
            assert!(
                d * policy.action_dv(d, v) < 0.0,
                "safety rule at d = {d}, v = {v}"
            );
        }
    }
    // Rising fast just below the target: brake (less thrust than at rest).
    assert!(policy.action_dv(-0.2, 0.3) < policy.action_dv(-0.2, 0.0));
}

#[test]
fn refining_the_grid_does_not_change_the_policy_materially() {
    let coarse = DpPolicy::solve(key(DpConfig::default())).expect("converges");
    let fine = DpPolicy::solve(key(DpConfig {
        d_step_m: 0.05,
        v_step_mps: 0.0125,
        ..DpConfig::default()
    }))
    .expect("converges");
    let error = policy_error(&fine, |d, v| coarse.action_dv(d, v));
    let per_state = (error / 403.0).sqrt();
    eprintln!("coarse vs fine: sum of squares {error:.3}, RMS difference {per_state:.3}");
    assert!(per_state < 0.1, "RMS action difference {per_state}");
}

#[test]
fn the_cache_returns_the_same_policy_and_recomputes_a_damaged_file() {
    let dir = std::env::temp_dir().join(format!("blimp-dp-cache-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let config = DpConfig {
        d_step_m: 0.2,
        v_step_mps: 0.05,
        action_count: 17,
        ..DpConfig::default()
    };
    let first = DpPolicy::load_or_solve(key(config.clone()), &dir).expect("solves");
    let files: Vec<_> = std::fs::read_dir(&dir).expect("dir").collect();
    assert_eq!(files.len(), 1);
    let second = DpPolicy::load_or_solve(key(config.clone()), &dir).expect("loads");
    assert_eq!(first.action_dv(0.3, -0.1), second.action_dv(0.3, -0.1));
    let path = files[0].as_ref().expect("entry").path();
    std::fs::write(&path, b"{ not json").expect("damage");
    let third = DpPolicy::load_or_solve(key(config), &dir).expect("recomputes");
    assert_eq!(first.action_dv(0.3, -0.1), third.action_dv(0.3, -0.1));
    let _ = std::fs::remove_dir_all(&dir);
}
