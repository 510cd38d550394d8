//! The automatic search: seeded coordinate descent over a [`Space`], restarted from the best
//! set with a few dimensions changed (iterated local search).
//!
//! Start at the point of the base parameter set. In each **round**, visit every dimension
//! once, in an order shuffled by a ChaCha8 generator seeded with
//! [`SearchOptions::seed`] (the only randomness: the same seed, data and start give the
//! same result). For each dimension that has an effect in the current set (WLS sigma only
//! when WLS is on, ...), score every other legal value with the rest fixed and move to the
//! best one if it is strictly better. Parameter sets that fail validation (say `P2 <= P1`)
//! are skipped. Every set is scored once: results are cached by point, over the whole
//! search. A **descent** ends after a round that changed nothing or after
//! [`SearchOptions::max_rounds`] rounds.
//!
//! A descent ends in a set that no change of one dimension improves, which need not be the
//! best set: two dimensions that only help together (a larger window with a smaller median
//! filter, say) are never tried together. So after the first descent the search **restarts**
//! [`SearchOptions::restarts`] times: each restart takes the best set found so far, moves
//! [`SearchOptions::perturbed_dims`] of its active dimensions, drawn by the same generator,
//! to other legal values drawn by it, and descends again from there; the best set over all
//! descents is the result. The search stops when the restarts are spent, when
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
    /// Most rounds of one descent (the first, and each restart's).
    pub max_rounds: usize,
    pub max_evaluations: usize,
    /// No new set is scored once this much time has passed since the start.
    pub budget: Option<Duration>,
    /// Descents started again from the best set with a few dimensions changed at random,
    /// after the first one ends (iterated local search; 0: the plain descent).
    pub restarts: usize,
    /// How many dimensions a restart changes.
    pub perturbed_dims: usize,
}

impl Default for SearchOptions {
    fn default() -> Self {
        Self {
            seed: 1,
            max_rounds: 6,
            max_evaluations: 4000,
            budget: None,
            restarts: 16,
            perturbed_dims: 3,
        }
    }
}

/// What the search reports while it runs.
#[derive(Debug, Clone, PartialEq)]
pub enum SearchEvent {
    /// A round starts; `planned` is an upper bound of its evaluations; `descent` is 0 for
    /// the first descent, then the restart's number.
    RoundStarted {
        descent: usize,
        round: usize,
        planned: usize,
    },
    /// One parameter set was scored (cached repeats are not reported).
    Evaluated {
        evaluations: usize,
        score: f64,
        best: f64,
    },
    /// A round ended: `score` is where this descent stands, `best` the best of the whole
    /// search; `changes` names the keys the round moved.
    RoundFinished {
        descent: usize,
        round: usize,
        score: f64,
        best: f64,
        evaluations: usize,
        changes: Vec<String>,
    },
    /// A restart begins from the best set with `changes` applied (its score `score`).
    Restarted {
        descent: usize,
        score: f64,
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
    /// Rounds over all descents.
    pub rounds: usize,
    /// Restarts run (descents after the first).
    pub restarts: usize,
    /// The restart whose descent found the best set (0: the first descent).
    pub best_descent: usize,
    /// Why the search ended.
    pub stop: Stop,
}

/// Why a search ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Stop {
    /// Every restart was run; the last descent ended in a round that changed nothing.
    Converged,
    /// Every restart was run; the last descent stopped after
    /// [`SearchOptions::max_rounds`] rounds.
    Rounds,
    /// [`SearchOptions::max_evaluations`] sets were scored.
    Evaluations,
    /// The time budget was spent.
    Budget,
}

/// Seeded coordinate descent with restarts (see the module doc). `score` returns the value
/// to minimise.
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
    let mut rng = ChaCha8Rng::seed_from_u64(options.seed);
    let mut state = State {
        space,
        base,
        options,
        t0,
        cache: HashMap::new(),
        evaluations: 0,
        best: f64::INFINITY,
        rounds: 0,
    };
    let first = space.point_of(base);
    let start = space.apply(base, &first);
    start.validate()?;
    let start_score = state.eval(&first, &mut score, &mut on_event)?;
    state.best = start_score;
    let (mut best_point, mut stop) =
        state.descend(0, first, start_score, &mut rng, &mut score, &mut on_event)?;
    let mut best_descent = 0;
    let mut restarts = 0;
    while restarts < options.restarts && !matches!(stop, Stop::Evaluations | Stop::Budget) {
        restarts += 1;
        let Some((pt, changes)) = perturb(space, base, &best_point, options.perturbed_dims, &mut rng) else {
            break;
        };
        if let Some(limit) = state.out_of_limits() {
            stop = limit;
            break;
        }
        let s = state.eval(&pt, &mut score, &mut on_event)?;
        on_event(SearchEvent::Restarted {
            descent: restarts,
            score: s,
            changes,
        });
        let before = state.best;
        let (end, why) = state.descend(restarts, pt, s, &mut rng, &mut score, &mut on_event)?;
        stop = why;
        if state.best < before {
            best_point = end;
            best_descent = restarts;
        }
    }
    Ok(SearchResult {
        best: space.apply(base, &best_point),
        best_point,
        best_score: state.best,
        start_score,
        evaluations: state.evaluations,
        rounds: state.rounds,
        restarts,
        best_descent,
        stop,
    })
}

/// The best set with `n` of its active dimensions (chosen at random) moved to other legal
/// values chosen at random, and the changes as `key=value`; `None` when no valid such set
/// is found in a few tries.
fn perturb(
    space: &Space,
    base: &DepthParams,
    best: &Point,
    n: usize,
    rng: &mut ChaCha8Rng,
) -> Option<(Point, Vec<String>)> {
    let here = space.apply(base, best);
    let mut active: Vec<usize> = (0..space.dims.len())
        .filter(|&k| space.dims[k].is_active(&here) && space.dims[k].values.len() > 1)
        .collect();
    if active.is_empty() {
        return None;
    }
    for _ in 0..20 {
        active.shuffle(rng);
        let mut pt = best.clone();
        for &k in active.iter().take(n.max(1)) {
            let others: Vec<usize> = (0..space.dims[k].values.len())
                .filter(|&i| i != best[k])
                .collect();
            if let Some(&i) = others.choose(rng) {
                pt[k] = i;
            }
        }
        if space.apply(base, &pt).validate().is_ok() {
            let changes = describe(space, best, &pt);
            return Some((pt, changes));
        }
    }
    None
}

/// `key=value` for every dimension where `to` differs from `from`.
fn describe(space: &Space, from: &Point, to: &Point) -> Vec<String> {
    space
        .dims
        .iter()
        .enumerate()
        .filter(|&(j, _)| to[j] != from[j])
        .map(|(j, d)| format!("{}={}", short(d.name), d.label(d.values[to[j]])))
        .collect()
}

/// What the descents share: the cache of scored sets, the counts and the best score.
struct State<'a> {
    space: &'a Space,
    base: &'a DepthParams,
    options: SearchOptions,
    t0: Instant,
    cache: HashMap<Point, f64>,
    evaluations: usize,
    best: f64,
    rounds: usize,
}

impl State<'_> {
    /// The limit that is reached, if one is.
    fn out_of_limits(&self) -> Option<Stop> {
        if self.evaluations >= self.options.max_evaluations {
            Some(Stop::Evaluations)
        } else if self.options.budget.is_some_and(|b| self.t0.elapsed() >= b) {
            Some(Stop::Budget)
        } else {
            None
        }
    }

    /// The score of `pt`, scored once (cached); an invalid set scores infinity.
    fn eval<S, E>(&mut self, pt: &Point, score: &mut S, on_event: &mut E) -> Result<f64, DepthError>
    where
        S: FnMut(&DepthParams) -> Result<f64, DepthError>,
        E: FnMut(SearchEvent),
    {
        if let Some(s) = self.cache.get(pt) {
            return Ok(*s);
        }
        let p = self.space.apply(self.base, pt);
        let s = if p.validate().is_err() {
            f64::INFINITY
        } else {
            self.evaluations += 1;
            let s = score(&p)?;
            self.best = self.best.min(s);
            on_event(SearchEvent::Evaluated {
                evaluations: self.evaluations,
                score: s,
                best: self.best,
            });
            s
        };
        self.cache.insert(pt.clone(), s);
        Ok(s)
    }

    /// One coordinate descent from `current` (scored `here_score`); returns where it ended
    /// and why.
    fn descend<S, E>(
        &mut self,
        descent: usize,
        mut current: Point,
        mut here_score: f64,
        rng: &mut ChaCha8Rng,
        score: &mut S,
        on_event: &mut E,
    ) -> Result<(Point, Stop), DepthError>
    where
        S: FnMut(&DepthParams) -> Result<f64, DepthError>,
        E: FnMut(SearchEvent),
    {
        let space = self.space;
        let mut stop = Stop::Rounds;
        let mut round = 0;
        while round < self.options.max_rounds {
            if let Some(limit) = self.out_of_limits() {
                stop = limit;
                break;
            }
            round += 1;
            self.rounds += 1;
            let mut order: Vec<usize> = (0..space.dims.len()).collect();
            order.shuffle(rng);
            let planned = space.dims.iter().map(|d| d.values.len()).sum();
            on_event(SearchEvent::RoundStarted {
                descent,
                round,
                planned,
            });
            let round_start = current.clone();
            'dims: for &k in &order {
                let here = space.apply(self.base, &current);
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
                    // A switch turned on: also try it with each value of the first dimension
                    // it opens.
                    let opened = space.apply(self.base, &pt);
                    if let Some(j) = (0..space.dims.len()).find(|&j| {
                        j != k && !space.dims[j].is_active(&here) && space.dims[j].is_active(&opened)
                    }) {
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
                    if let Some(limit) = self.out_of_limits() {
                        stop = limit;
                        if let Some(pt) = moved_to.take() {
                            current = pt;
                        }
                        break 'dims;
                    }
                    let s = self.eval(&pt, score, on_event)?;
                    if s < here_score - 1e-9 {
                        here_score = s;
                        moved_to = Some(pt);
                    }
                }
                if let Some(pt) = moved_to {
                    current = pt;
                }
            }
            let changes = describe(space, &round_start, &current);
            on_event(SearchEvent::RoundFinished {
                descent,
                round,
                score: here_score,
                best: self.best,
                evaluations: self.evaluations,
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
        Ok((current, stop))
    }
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

    /// A score whose best sets need two dimensions changed together: block size >= 7 helps
    /// only with uniqueness <= 5, and each alone makes it worse. The start (5, 10) is a
    /// local minimum that the plain descent cannot leave; the restarts find the basin.
    fn coupled(p: &DepthParams) -> Result<f64, DepthError> {
        let m = &p.matcher;
        let (big, low) = (m.block_size >= 7, m.uniqueness_ratio <= 5);
        Ok(match (big, low) {
            (true, true) => 0.5 + f64::from(m.uniqueness_ratio) / 100.0,
            (false, false) => 1.0,
            _ => 2.0,
        })
    }

    #[test]
    fn restarts_leave_a_minimum_that_no_single_change_improves() {
        let base = DepthParams::preset("plain-sgbm").unwrap_or_else(|e| panic!("{e}"));
        let space = Space::new(Algorithm::Sgbm, 450, &base);
        let run = |restarts| {
            coordinate_descent(
                &space,
                &base,
                SearchOptions {
                    seed: 2,
                    restarts,
                    perturbed_dims: 4,
                    max_evaluations: 100_000,
                    ..SearchOptions::default()
                },
                coupled,
                |_| {},
            )
            .unwrap_or_else(|e| panic!("{e}"))
        };
        let plain = run(0);
        assert_eq!(plain.best_score, 1.0, "the plain descent stays at the start");
        assert_eq!((plain.restarts, plain.best_descent), (0, 0));
        let r = run(300);
        assert_eq!(
            r.best_score, 0.5,
            "the restarts find the coupled basin and its floor"
        );
        assert!(r.best.matcher.block_size >= 7 && r.best.matcher.uniqueness_ratio == 0);
        assert!(r.best_descent > 0 && r.restarts == 300);
        assert_eq!(r.stop, Stop::Converged);
        let again = run(300);
        assert_eq!(
            (again.best_point, again.evaluations),
            (r.best_point.clone(), r.evaluations)
        );
    }
}
