//! `run.history`: the learning loop's per-iteration record of what the
//! rollouts produced (issue 11): note counts on tetherball (which way each
//! episode wound), reward-term means on hockey, and the same from scripts.

use modpol::experiment::runner::{learn, LearnOptions};
use modpol::learn::reps::Reps;
use modpol::policy::linear_gaussian::WeightedMl;
use modpol::rng::stream;
use modpol::task::hockey::{HockeyOptions, HockeyTarget};
use modpol::task::tetherball::{TetherOptions, Tetherball};
use modpol::task::Task;

fn opts(iterations: usize, episodes: usize) -> LearnOptions {
    LearnOptions {
        iterations,
        episodes: Some(episodes),
        trials: 1,
        seed: 9,
        eval_episodes: 1,
        ..Default::default()
    }
}

/// The episodes of iteration `it` of trial 0, rolled out again by hand.
fn replay_outcomes(
    task: &dyn Task,
    policy: &dyn modpol::policy::Policy,
    seed: u64,
    it: usize,
    episodes: usize,
) -> Vec<modpol::task::Outcome> {
    (0..episodes)
        .map(|e| {
            let mut rng = stream(seed, 0, ((it as u64) << 32) | e as u64);
            let s = task.try_sample_context(&mut rng).unwrap();
            let th = policy.sample(&s, &mut rng).unwrap();
            task.rollout(&s, &th, &mut rng).unwrap()
        })
        .collect()
}

#[test]
fn tetherball_history_counts_the_winding_sides() {
    let task = Tetherball::new(TetherOptions::default()).unwrap();
    let std = vec![0.05; task.param_dim()];
    let p0 = task.initial_policy(&std).unwrap();
    let reps = Reps::new(1.0, None, WeightedMl::default()).unwrap();
    let run = learn(&task, &p0, &reps, &opts(1, 6)).unwrap();
    let h = &run.history[0];
    assert_eq!(h.len(), 1);
    // The record counts exactly what the first iteration's six episodes did.
    let outs = replay_outcomes(&task, &p0, 9, 0, 6);
    let note = |o: &modpol::task::Outcome| {
        o.notes
            .iter()
            .find(|(k, _)| k == "direction")
            .map(|(_, v)| v.clone())
            .unwrap()
    };
    let mut total = 0;
    for side in ["anticlockwise", "clockwise", "none"] {
        let n = outs.iter().filter(|o| note(o) == side).count();
        assert_eq!(h[0].note_count("direction", side), n, "{side}");
        total += n;
    }
    assert_eq!(total, 6);
    let mean_speed = outs
        .iter()
        .map(|o| o.term("winding_speed").unwrap())
        .sum::<f64>()
        / 6.0;
    assert!(
        (h[0].term("winding_speed").unwrap() - mean_speed).abs()
            <= 1e-12 * mean_speed.abs().max(1.0)
    );
}

#[test]
fn hockey_history_has_the_mean_of_each_reward_term() {
    let task = HockeyTarget::new(HockeyOptions::default()).unwrap();
    let std = vec![0.02; task.param_dim()];
    let p0 = task.initial_policy(&std).unwrap();
    let reps = Reps::new(1.0, None, WeightedMl::default()).unwrap();
    let run = learn(&task, &p0, &reps, &opts(1, 4)).unwrap();
    let rec = &run.history[0][0];
    let outs = replay_outcomes(&task, &p0, 9, 0, 4);
    for (name, _) in &outs[0].terms {
        let mean = outs.iter().map(|o| o.term(name).unwrap()).sum::<f64>() / 4.0;
        let got = rec
            .term(name)
            .unwrap_or_else(|| panic!("no mean of {name}"));
        assert!(
            (got - mean).abs() <= 1e-12 * mean.abs().max(1.0),
            "{name}: {got} vs {mean}"
        );
    }
    let mean_reward = outs.iter().map(|o| o.reward).sum::<f64>() / 4.0;
    assert!((rec.mean_reward - mean_reward).abs() <= 1e-12 * mean_reward.abs().max(1.0));
    assert_eq!((rec.iteration, rec.interactions, rec.episodes), (0, 4, 4));
}

#[test]
fn scripts_read_the_history() {
    let mut rt = modpol::Runtime::new();
    let out = rt
        .eval(
            r#"
        let t = task(#{ context_dim: 1, param_dim: 1, context: || [rand()],
                        reward: |s, th| #{ reward: -((th[0] - s[0]) ** 2),
                                           terms: #{ gap: (th[0] - s[0]).abs() },
                                           notes: #{ side: if th[0] > s[0] { "above" } else { "below" } } } });
        let p = linear_gaussian(#{ mean: [0.0], std: 0.5, context_dim: 1 });
        let run = learn(t, p, reps(#{ epsilon: 0.5 }), #{ iterations: 10, episodes: 40, trials: 2, seed: 4 });
        let h = run.history;
        [h.len(), h[2].episodes, h[2].notes.side.above + h[2].notes.side.below,
         h[0].terms.gap > h[9].terms.gap, run.trial_history.len(), run.trial_history[1][2].episodes,
         h[0].terms.gap, h[9].terms.gap, h[0].mean_reward, h[9].mean_reward]
        "#,
        )
        .unwrap()
        .into_array()
        .unwrap();
    let text: Vec<String> = out.iter().map(|d| d.to_string()).collect();
    assert_eq!(text[..6], ["10", "80", "80", "true", "2", "40"], "{text:?}");
}
