//! The automatic search: seeded coordinate descent over a [`Space`].
//!
//! Start at the point of the base parameter set. In each **round**, visit every dimension
//! once, in an order shuffled by a ChaCha8 generator seeded with
//! [`SearchOptions::seed`] (the only randomness: the same seed, data and start give the
//! same result). For each dimension that has an effect in the current set (WLS sigma only
//! when WLS is on, ...), score every other legal value with the rest fixed and move to the
//! best one if it is strictly better. Parameter sets that fail validation (say `P2 <= P1`)
//! are skipped. Every set is scored once: results are cached by point. The search stops
//! after a round that changed nothing, after [`SearchOptions::max_rounds`] rounds, when
//! [`SearchOptions::max_evaluations`] sets have been scored, or when the time budget
//! [`SearchOptions::budget`] is spent (the one limit that makes the result depend on the
//! machine's speed; without it the search is reproducible).
//!
//! A switch that opens dimensions of its own (WLS, the left-right check, hole filling) is
//! also tried together with each value of its first dependent dimension, so that turning
//! WLS on is judged with a good lambda and not only with the base file's.

use std::collections::HashMap;
use std::time::{Duration, Instant};

use rand::seq::SliceRandom;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

use super::space::{short, Point, Space};
use crate::error::DepthError;
use crate::params::DepthParams;

/// Limits and seed of [`coordinate_descent`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct SearchOptions {
    pub seed: u64,
    pub max_rounds: usize,
    pub max_evaluations: usize,
    /// No new set is scored once this much time has passed since the start.
    pub budget: Option<Duration>,
}

impl Default for SearchOptions {
    fn default() -> Self {
        Self {
            seed: 1,
            max_rounds: 6,
            max_evaluations: 1500,
            budget: None,
        }
    }
}

/// What the search reports while it runs.
#[derive(Debug, Clone, PartialEq)]
pub enum SearchEvent {
    /// A round starts; `planned` is an upper bound of its evaluations.
    RoundStarted { round: usize, planned: usize },
    /// One parameter set was scored (cached repeats are not reported).
    Evaluated {
        evaluations: usize,
        score: f64,
        best: f64,
    },
    /// A round ended with this best score; `changes` names the keys it moved.
    RoundFinished {
        round: usize,
        best: f64,
        evaluations: usize,
        changes: Vec<String>,
    },
}

/// The outcome of a search.
#[derive(Debug, Clone)]
pub struct SearchResult {
    pub best: DepthParams,
    pub best_point: Point,
    pub best_score: f64,
    pub start_score: f64,
    pub evaluations: usize,
    pub rounds: usize,
    /// Why the search ended.
    pub stop: Stop,
}

/// Why a search ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Stop {
    /// A whole round changed nothing.
    Converged,
    /// [`SearchOptions::max_rounds`] rounds were run.
    Rounds,
    /// [`SearchOptions::max_evaluations`] sets were scored.
    Evaluations,
    /// The time budget was spent.
    Budget,
}

/// Seeded coordinate descent (see the module doc). `score` returns the value to minimise.
pub fn coordinate_descent<S, E>(
    space: &Space,
    base: &DepthParams,
    options: SearchOptions,
    mut score: S,
    mut on_event: E,
) -> Result<SearchResult, DepthError>
where
    S: FnMut(&DepthParams) -> Result<f64, DepthError>,
    E: FnMut(SearchEvent),
{
    let t0 = Instant::now();
    let over_budget = || options.budget.is_some_and(|b| t0.elapsed() >= b);
    let mut stop = Stop::Rounds;
    let mut rng = ChaCha8Rng::seed_from_u64(options.seed);
    let mut cache: HashMap<Point, f64> = HashMap::new();
    let mut evaluations = 0usize;
    let mut current = space.point_of(base);
    let start = space.apply(base, &current);
    start.validate()?;
    let start_score = score(&start)?;
    evaluations += 1;
    cache.insert(current.clone(), start_score);
    let mut best = start_score;
    let mut rounds = 0;
    let mut eval =
        |pt: &Point, best: f64, evaluations: &mut usize, on_event: &mut E| -> Result<f64, DepthError> {
            if let Some(s) = cache.get(pt) {
                return Ok(*s);
            }
            let p = space.apply(base, pt);
            let s = if p.validate().is_err() {
                f64::INFINITY
            } else {
                *evaluations += 1;
                let s = score(&p)?;
                on_event(SearchEvent::Evaluated {
                    evaluations: *evaluations,
                    score: s,
                    best: best.min(s),
                });
                s
            };
            cache.insert(pt.clone(), s);
            Ok(s)
        };
    while rounds < options.max_rounds && evaluations < options.max_evaluations {
        rounds += 1;
        let mut order: Vec<usize> = (0..space.dims.len()).collect();
        order.shuffle(&mut rng);
        let planned = space.dims.iter().map(|d| d.values.len()).sum();
        on_event(SearchEvent::RoundStarted {
            round: rounds,
            planned,
        });
        let round_start = current.clone();
        for &k in &order {
            let here = space.apply(base, &current);
            let dim = &space.dims[k];
            if !dim.is_active(&here) {
                continue;
            }
            let mut candidates: Vec<Point> = Vec::new();
            for i in 0..dim.values.len() {
                if i == current[k] {
                    continue;
                }
                let mut pt = current.clone();
                pt[k] = i;
                candidates.push(pt.clone());
                // A switch turned on: also try it with each value of the first dimension it
                // opens.
                let opened = space.apply(base, &pt);
                if let Some(j) = (0..space.dims.len())
                    .find(|&j| j != k && !space.dims[j].is_active(&here) && space.dims[j].is_active(&opened))
                {
                    for a in 0..space.dims[j].values.len() {
                        if a != pt[j] {
                            let mut with = pt.clone();
                            with[j] = a;
                            candidates.push(with);
                        }
                    }
                }
            }
            let mut moved_to: Option<Point> = None;
            for pt in candidates {
                if evaluations >= options.max_evaluations {
                    stop = Stop::Evaluations;
                    break;
                }
                if over_budget() {
                    stop = Stop::Budget;
                    break;
                }
                let s = eval(&pt, best, &mut evaluations, &mut on_event)?;
                if s < best - 1e-9 {
                    best = s;
                    moved_to = Some(pt);
                }
            }
            if let Some(pt) = moved_to {
                current = pt;
            }
        }
        let changes: Vec<String> = space
            .dims
            .iter()
            .enumerate()
            .filter(|&(j, _)| current[j] != round_start[j])
            .map(|(j, d)| format!("{}={}", short(d.name), d.label(d.values[current[j]])))
            .collect();
        on_event(SearchEvent::RoundFinished {
            round: rounds,
            best,
            evaluations,
            changes: changes.clone(),
        });
        if matches!(stop, Stop::Evaluations | Stop::Budget) {
            break;
        }
        if changes.is_empty() {
            stop = Stop::Converged;
            break;
        }
    }
    let best_params = space.apply(base, &current);
    Ok(SearchResult {
        best: best_params,
        best_point: current,
        best_score: best,
        start_score,
        evaluations,
        rounds,
        stop,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::params::Algorithm;

    /// A made-up score with its minimum at block size 7, 6 uniqueness... : the descent must
    /// find it, reproducibly for one seed.
    fn toy(p: &DepthParams) -> Result<f64, DepthError> {
        let m = &p.matcher;
        Ok(f64::from((m.block_size - 7).abs())
            + f64::from((m.uniqueness_ratio - 5).abs())
            + f64::from((m.num_disparities - 96).abs()) / 16.0
            + if p.post.wls {
                (p.post.wls_lambda - 4000.0).abs() / 1000.0
            } else {
                10.0
            })
    }

    #[test]
    fn finds_the_minimum_of_a_separable_score_and_repeats_for_a_seed() {
        let base = DepthParams::preset("plain-sgbm").unwrap_or_else(|e| panic!("{e}"));
        let space = Space::new(Algorithm::Sgbm, 450, &base);
        let run = |seed| {
            coordinate_descent(
                &space,
                &base,
                SearchOptions {
                    seed,
                    ..SearchOptions::default()
                },
                toy,
                |_| {},
            )
            .unwrap_or_else(|e| panic!("{e}"))
        };
        let r = run(3);
        assert_eq!(r.best_score, 0.0);
        assert_eq!(r.best.matcher.block_size, 7);
        assert!(r.best.post.wls, "WLS is found together with its lambda");
        assert_eq!(r.best.post.wls_lambda, 4000.0);
        let again = run(3);
        assert_eq!(again.best_point, r.best_point);
        assert_eq!(again.evaluations, r.evaluations);
        assert!(r.start_score > r.best_score);
        assert_eq!(r.stop, Stop::Converged);
    }
}
