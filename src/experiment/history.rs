//! A compact record of what each iteration's rollouts produced, kept by the
//! learning loop beside the curve: the mean of every reward term and how often
//! each value of each note occurred (tetherball: how many episodes wound
//! anticlockwise vs clockwise; hockey: the mean `min_distance`). The outcomes
//! themselves are not kept (their paths are large); this is what scripts plot
//! or print about the course of learning.

use crate::task::Outcome;
use serde::{Deserialize, Serialize};

/// A note key with more distinct values than this in one iteration (free
/// text, such as a clamping report) has its rarer values counted together
/// under [`OTHER`], so a record stays small whatever the notes say.
pub const MAX_NOTE_VALUES: usize = 8;

/// The value under which the rarer values of a note are counted.
pub const OTHER: &str = "(other)";

/// The count of one note value.
pub type NoteCounts = Vec<(String, usize)>;

/// One iteration's rollouts, summarised.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct IterationRecord {
    /// The iteration (0-based) whose rollouts these are; the update after
    /// them produced curve point `iteration + 1`.
    pub iteration: usize,
    /// Real rollouts used so far, these included.
    pub interactions: usize,
    /// The number of rollouts summarised.
    pub episodes: usize,
    /// The mean reward of the rollouts (with exploration).
    pub mean_reward: f64,
    /// The mean of each reward term, in the order the outcomes name them
    /// (a term missing from some outcomes is averaged over those that have it).
    pub terms: Vec<(String, f64)>,
    /// For each note key, how many rollouts had each value (most frequent
    /// first, ties in order of first appearance).
    pub notes: Vec<(String, NoteCounts)>,
    /// For a policy made of options (a mixture), how many were alive after
    /// this iteration's update (summed over trials in a merged record).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub options: Option<usize>,
    /// How many of those options' means belong to each of the task's
    /// solutions ([`crate::task::Task::solution_label`]; empty when the task
    /// does not tell them apart), most frequent first.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub option_labels: NoteCounts,
}

impl IterationRecord {
    /// Summarise the outcomes of one iteration.
    pub fn from_outcomes(iteration: usize, interactions: usize, outcomes: &[Outcome]) -> Self {
        let n = outcomes.len();
        let mean_reward = if n == 0 {
            f64::NAN
        } else {
            outcomes.iter().map(|o| o.reward).sum::<f64>() / n as f64
        };
        let mut sums: Vec<(String, f64, usize)> = Vec::new();
        let mut notes: Vec<(String, NoteCounts)> = Vec::new();
        for o in outcomes {
            for (k, v) in &o.terms {
                match sums.iter_mut().find(|(name, _, _)| name == k) {
                    Some((_, s, c)) => {
                        *s += v;
                        *c += 1;
                    }
                    None => sums.push((k.clone(), *v, 1)),
                }
            }
            for (k, v) in &o.notes {
                let counts = match notes.iter_mut().position(|(name, _)| name == k) {
                    Some(i) => &mut notes[i].1,
                    None => {
                        notes.push((k.clone(), Vec::new()));
                        &mut notes.last_mut().expect("just pushed").1
                    }
                };
                match counts.iter_mut().find(|(val, _)| val == v) {
                    Some((_, c)) => *c += 1,
                    None => counts.push((v.clone(), 1)),
                }
            }
        }
        for (_, counts) in &mut notes {
            // Stable: ties keep their order of first appearance.
            counts.sort_by_key(|c| std::cmp::Reverse(c.1));
            if counts.len() > MAX_NOTE_VALUES {
                let rest: usize = counts[MAX_NOTE_VALUES - 1..].iter().map(|(_, c)| c).sum();
                counts.truncate(MAX_NOTE_VALUES - 1);
                counts.push((OTHER.to_string(), rest));
            }
        }
        IterationRecord {
            iteration,
            interactions,
            episodes: n,
            mean_reward,
            terms: sums
                .into_iter()
                .map(|(k, s, c)| (k, s / c as f64))
                .collect(),
            notes,
            options: None,
            option_labels: Vec::new(),
        }
    }

    /// The record with the number of live options and the labels of their
    /// means (one label per option that has one).
    pub fn with_options(mut self, options: usize, labels: &[String]) -> Self {
        self.options = Some(options);
        let mut counts: NoteCounts = Vec::new();
        for l in labels {
            match counts.iter_mut().find(|(v, _)| v == l) {
                Some((_, c)) => *c += 1,
                None => counts.push((l.clone(), 1)),
            }
        }
        counts.sort_by_key(|c| std::cmp::Reverse(c.1));
        self.option_labels = counts;
        self
    }

    /// The records of one iteration over several trials as one: the mean
    /// reward and the term means averaged over the records (each trial counts
    /// once), note counts and episodes summed, interactions as in the first.
    pub fn merge(records: &[&IterationRecord]) -> IterationRecord {
        let Some(first) = records.first() else {
            return IterationRecord::from_outcomes(0, 0, &[]);
        };
        let k = records.len() as f64;
        let mut terms: Vec<(String, f64, usize)> = Vec::new();
        let mut notes: Vec<(String, NoteCounts)> = Vec::new();
        for r in records {
            for (name, v) in &r.terms {
                match terms.iter_mut().find(|(n, _, _)| n == name) {
                    Some((_, s, c)) => {
                        *s += v;
                        *c += 1;
                    }
                    None => terms.push((name.clone(), *v, 1)),
                }
            }
            for (key, counts) in &r.notes {
                let into = match notes.iter().position(|(n, _)| n == key) {
                    Some(i) => &mut notes[i].1,
                    None => {
                        notes.push((key.clone(), Vec::new()));
                        &mut notes.last_mut().expect("just pushed").1
                    }
                };
                for (val, c) in counts {
                    match into.iter_mut().find(|(v, _)| v == val) {
                        Some((_, n)) => *n += c,
                        None => into.push((val.clone(), *c)),
                    }
                }
            }
        }
        for (_, counts) in &mut notes {
            counts.sort_by_key(|c| std::cmp::Reverse(c.1));
        }
        let options = records
            .iter()
            .map(|r| r.options)
            .try_fold(0usize, |acc, o| o.map(|o| acc + o));
        let mut option_labels: NoteCounts = Vec::new();
        for r in records {
            for (val, c) in &r.option_labels {
                match option_labels.iter_mut().find(|(v, _)| v == val) {
                    Some((_, n)) => *n += c,
                    None => option_labels.push((val.clone(), *c)),
                }
            }
        }
        option_labels.sort_by_key(|c| std::cmp::Reverse(c.1));
        IterationRecord {
            iteration: first.iteration,
            interactions: first.interactions,
            episodes: records.iter().map(|r| r.episodes).sum(),
            mean_reward: records.iter().map(|r| r.mean_reward).sum::<f64>() / k,
            terms: terms
                .into_iter()
                .map(|(n, s, c)| (n, s / c as f64))
                .collect(),
            notes,
            options,
            option_labels,
        }
    }

    /// The mean of the term `name`, if the outcomes had it.
    pub fn term(&self, name: &str) -> Option<f64> {
        self.terms.iter().find(|(k, _)| k == name).map(|(_, v)| *v)
    }

    /// How many rollouts had note `key` equal to `value` (0 if none).
    pub fn note_count(&self, key: &str, value: &str) -> usize {
        self.notes
            .iter()
            .find(|(k, _)| k == key)
            .and_then(|(_, c)| c.iter().find(|(v, _)| v == value))
            .map(|(_, c)| *c)
            .unwrap_or(0)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn outcome(reward: f64, dist: f64, side: &str) -> Outcome {
        Outcome {
            reward,
            terms: vec![("dist".into(), dist)],
            notes: vec![("side".into(), side.into())],
            ..Default::default()
        }
    }

    #[test]
    fn means_and_counts() {
        let os = [
            outcome(1.0, 0.5, "left"),
            outcome(2.0, 1.5, "right"),
            outcome(4.0, 2.5, "right"),
        ];
        let r = IterationRecord::from_outcomes(3, 80, &os);
        assert_eq!(r.mean_reward, 7.0 / 3.0);
        assert_eq!(r.term("dist"), Some(1.5));
        assert_eq!(r.note_count("side", "right"), 2);
        assert_eq!(r.note_count("side", "left"), 1);
        assert_eq!(r.notes[0].1[0].0, "right", "most frequent first");
        assert_eq!((r.iteration, r.interactions, r.episodes), (3, 80, 3));
    }

    #[test]
    fn merging_trials_sums_counts_and_averages_means() {
        let a = IterationRecord::from_outcomes(2, 40, &[outcome(1.0, 1.0, "left")]);
        let b = IterationRecord::from_outcomes(
            2,
            40,
            &[outcome(3.0, 2.0, "right"), outcome(5.0, 4.0, "left")],
        );
        let m = IterationRecord::merge(&[&a, &b]);
        assert_eq!(m.mean_reward, (1.0 + 4.0) / 2.0);
        assert_eq!(m.term("dist"), Some((1.0 + 3.0) / 2.0));
        assert_eq!(m.note_count("side", "left"), 2);
        assert_eq!(m.note_count("side", "right"), 1);
        assert_eq!(m.episodes, 3);
    }

    #[test]
    fn free_text_notes_stay_bounded() {
        let os: Vec<Outcome> = (0..20)
            .map(|i| outcome(0.0, 0.0, &format!("v{i}")))
            .collect();
        let r = IterationRecord::from_outcomes(0, 20, &os);
        let counts = &r.notes[0].1;
        assert_eq!(counts.len(), MAX_NOTE_VALUES);
        assert_eq!(
            counts.last().unwrap(),
            &(OTHER.to_string(), 20 - (MAX_NOTE_VALUES - 1))
        );
        assert_eq!(counts.iter().map(|(_, c)| c).sum::<usize>(), 20);
    }
}
