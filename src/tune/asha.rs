//! Asynchronous successive halving (ASHA, Li et al. 2020) with its promotions decided in a fixed
//! order, so that the study's outcome does not depend on which worker finished first.
//!
//! Plain ASHA promotes a trial to the next rung as soon as it is in the top 1/η of the trials
//! that have *finished* its rung, so its result depends on the order in which trainings end —
//! on the machine's load and on the number of workers. Here a rung's trials are considered in
//! their entry order (trial index on the first rung, the order of promotion above): a trial goes
//! on as soon as it is in the top ⌊k/η⌋ of the first k entrants of its rung and those k have all
//! finished. That is exactly what ASHA does when the trainings end in entry order, and it is a
//! function of the scores alone: one worker or ten, killed or not, the same trials are trained to
//! the same rungs. Workers stay busy as in ASHA (a rung does not wait for its slowest trial,
//! only for the trials before it), and new first-rung trials fill the gaps.
//!
//! When a rung is complete (its entrants all finished and none can still enter) and nobody was
//! promoted from it, its best scored trial goes on, so that the last rung is reached even with
//! fewer than η trials. A failed trial (no score) is never promoted.

use std::collections::BTreeMap;

/// The outcome of the trainings that finished: the score of each trial × rung (None: failed).
pub type Finished = BTreeMap<(usize, usize), Option<f64>>;

/// Which trials entered each rung, in entry order, given the finished trainings.
#[derive(Debug, Clone, PartialEq)]
pub struct Ladder {
    /// `entrants[r]`: the trials that entered rung r, in entry order.
    pub entrants: Vec<Vec<usize>>,
    /// `complete[r]`: no trial can enter rung r any more and every entrant has finished it.
    pub complete: Vec<bool>,
}

/// Whether trial a ranks before trial b on a rung: the higher score, then the lower index;
/// failed trials last.
fn ranks_before(a: (usize, Option<f64>), b: (usize, Option<f64>)) -> std::cmp::Ordering {
    let key = |s: Option<f64>| s.unwrap_or(f64::NEG_INFINITY);
    key(b.1).total_cmp(&key(a.1)).then(a.0.cmp(&b.0))
}

impl Ladder {
    /// Replays the promotions of a study of `trials` trials over `rungs` rungs.
    pub fn new(trials: usize, rungs: usize, eta: usize, finished: &Finished) -> Ladder {
        let mut entrants: Vec<Vec<usize>> = vec![(0..trials).collect()];
        let mut complete = Vec::with_capacity(rungs);
        for rung in 0..rungs {
            let here = &entrants[rung];
            let scores: Vec<Option<Option<f64>>> = here
                .iter()
                .map(|&t| finished.get(&(t, rung)).copied())
                .collect();
            let finished_prefix = scores.iter().take_while(|s| s.is_some()).count();
            let entry_closed = rung == 0 || complete[rung - 1];
            complete.push(entry_closed && finished_prefix == here.len());
            if rung + 1 == rungs {
                break;
            }
            let mut promoted: Vec<usize> = Vec::new();
            let mut prefix: Vec<(usize, Option<f64>)> = Vec::with_capacity(finished_prefix);
            for (&trial, score) in here.iter().zip(&scores).take(finished_prefix) {
                prefix.push((trial, score.flatten()));
                prefix.sort_by(|&a, &b| ranks_before(a, b));
                let mut fresh: Vec<usize> = prefix
                    .iter()
                    .take(prefix.len() / eta)
                    .filter(|(t, s)| s.is_some() && !promoted.contains(t))
                    .map(|&(t, _)| t)
                    .collect();
                fresh.sort_unstable();
                promoted.extend(fresh);
            }
            if promoted.is_empty() && complete[rung] {
                promoted.extend(prefix.first().filter(|(_, s)| s.is_some()).map(|&(t, _)| t));
            }
            entrants.push(promoted);
        }
        Ladder { entrants, complete }
    }

    /// The trainings still to do (not finished), highest rung first (ASHA's preference for
    /// promotions over new trials), each rung in entry order.
    pub fn pending(&self, finished: &Finished) -> Vec<(usize, usize)> {
        (0..self.entrants.len())
            .rev()
            .flat_map(|rung| {
                self.entrants[rung]
                    .iter()
                    .filter(move |&&t| !finished.contains_key(&(t, rung)))
                    .map(move |&t| (t, rung))
            })
            .collect()
    }

    /// The trials that reached the last rung and finished it, best first.
    pub fn ranked_last(&self, finished: &Finished) -> Vec<usize> {
        let last = self.entrants.len() - 1;
        let mut done: Vec<(usize, Option<f64>)> = self.entrants[last]
            .iter()
            .filter_map(|&t| finished.get(&(t, last)).map(|&s| (t, s)))
            .collect();
        done.sort_by(|&a, &b| ranks_before(a, b));
        done.into_iter().map(|(t, _)| t).collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn finished(items: &[((usize, usize), Option<f64>)]) -> Finished {
        items.iter().copied().collect()
    }

    #[test]
    fn a_trial_goes_on_once_it_leads_a_finished_prefix() {
        // η = 3: after the first three entrants, the best of them goes on; a later trial that
        // beats everyone goes on too once six have finished.
        let f = finished(&[
            ((0, 0), Some(1.0)),
            ((1, 0), Some(5.0)),
            ((2, 0), Some(3.0)),
            ((4, 0), Some(9.0)),
        ]);
        let ladder = Ladder::new(6, 2, 3, &f);
        assert_eq!(ladder.entrants[1], vec![1], "trial 3 is still running");
        assert_eq!(ladder.complete, vec![false, false]);
        assert_eq!(ladder.pending(&f), vec![(1, 1), (3, 0), (5, 0)]);

        let mut f = f;
        f.insert((3, 0), Some(0.0));
        f.insert((5, 0), Some(2.0));
        let ladder = Ladder::new(6, 2, 3, &f);
        // Prefix of 5: the top 1 is trial 4 (9.0); prefix of 6: the top 2 are 4 and 1.
        assert_eq!(ladder.entrants[1], vec![1, 4]);
        assert_eq!(ladder.complete, vec![true, false]);
    }

    #[test]
    fn promotions_do_not_depend_on_the_order_trainings_end() {
        let all = [
            ((0, 0), Some(2.0)),
            ((1, 0), Some(7.0)),
            ((2, 0), Some(4.0)),
            ((3, 0), None),
            ((4, 0), Some(8.0)),
            ((5, 0), Some(1.0)),
        ];
        let reference = Ladder::new(6, 2, 2, &finished(&all));
        // However the finished set grew, the entrants only ever grow, and end the same.
        for cut in 0..all.len() {
            let part = Ladder::new(6, 2, 2, &finished(&all[..cut]));
            assert!(
                reference.entrants[1].starts_with(&part.entrants[1]),
                "{part:?}"
            );
        }
        assert_eq!(reference.entrants[1], vec![1, 2, 4]);
    }

    #[test]
    fn a_complete_rung_sends_its_best_on_even_below_eta_trials() {
        let f = finished(&[((0, 0), Some(2.0)), ((1, 0), Some(3.0))]);
        let ladder = Ladder::new(2, 3, 3, &f);
        assert_eq!(ladder.entrants[1], vec![1]);
        let mut f = f;
        f.insert((1, 1), Some(4.0));
        let ladder = Ladder::new(2, 3, 3, &f);
        assert_eq!(ladder.entrants[2], vec![1]);
        assert_eq!(ladder.pending(&f), vec![(1, 2)]);
        f.insert((1, 2), Some(5.0));
        let ladder = Ladder::new(2, 3, 3, &f);
        assert!(ladder.pending(&f).is_empty() && ladder.complete.iter().all(|&c| c));
        assert_eq!(ladder.ranked_last(&f), vec![1]);
    }

    #[test]
    fn the_last_rung_ranks_by_score_then_index_with_failed_trials_last() {
        let f = finished(&[
            ((0, 0), Some(7.0)),
            ((1, 0), None),
            ((2, 0), Some(8.5)),
            ((3, 0), Some(8.5)),
            ((4, 0), Some(-20.0)),
        ]);
        assert_eq!(
            Ladder::new(5, 1, 3, &f).ranked_last(&f),
            vec![2, 3, 0, 4, 1]
        );
    }

    #[test]
    fn failed_trials_never_go_on() {
        let f = finished(&[((0, 0), None), ((1, 0), None)]);
        let ladder = Ladder::new(2, 2, 2, &f);
        assert!(ladder.entrants[1].is_empty());
        assert!(ladder.pending(&f).is_empty());
        assert!(ladder.ranked_last(&f).is_empty());
    }
}
