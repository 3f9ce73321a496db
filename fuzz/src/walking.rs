//! Target 3: arbitrary footstep plans and states through the walking
//! solver of `lmpc-walking`.
//!
//! One input decodes to a horizon `N`, a pendulum (period, height), cost
//! weights, a list of supports (centre, yaw, half sizes, duration), an
//! initial state, pushes and a number of ticks ([`decode_walking`]). The body
//! ([`walking`]) then checks, panicking on any breach:
//!
//! * plan validation (`FootstepPlan::new`): it refuses exactly the plans the
//!   documented rules refuse, with the error of the first offending support,
//!   a one-line message, and an accepted plan survives its JSON form;
//! * the offline cache (`MpcCache::new`): refused with a typed error, or
//!   accepted with finite matrices;
//! * per tick of a closed loop (driven by the structured cold exact answer),
//!   the same QP through five solvers: structured cold exact, warm exact,
//!   warm add-only with the paper's 2-iteration limit, and the dense
//!   Cholesky and Gram-Schmidt paths (start and mode from the input). Every
//!   answer must be `Ok` with a finite first jerk whose closed-loop ZMP
//!   lies inside the next support, and a predicted ZMP trajectory inside
//!   every support of the horizon, to a tolerance scaled by the magnitudes
//!   that enter the computation; exact answers must agree with each other
//!   on well-scaled inputs. An `Err` must be a one-line typed error, and is
//!   only accepted where the input makes it legitimate: a state that is not
//!   finite or beyond 1e6 (m, m/s, m/s^2), support coordinates beyond 1e6 m,
//!   or support bounds that are not finite.

use crate::Bytes;
use lmpc_walking::cache::{CacheError, MpcCache, State, Weights};
use lmpc_walking::dense_mpc::{CholeskyMpc, GramSchmidtMpc};
use lmpc_walking::horizon::Horizon;
use lmpc_walking::model::Lipm;
use lmpc_walking::plan::{FootstepPlan, PlanError, PlanTable, Support};
use lmpc_walking::structured::StructuredMpc;
use lmpc_walking::tick::{SolveError, SolveOptions, Start, TickOutput, TickSolver};
use qp_core::{Mode, Status};
use std::sync::Arc;

/// Relative tolerance of the ZMP feasibility checks.
pub const ZMP_TOL: f64 = 1e-7;
/// Relative tolerance when exact answers are compared (well-scaled inputs).
pub const AGREE_TOL: f64 = 1e-5;

/// A decoded walking input.
#[derive(Debug, Clone)]
pub struct WalkingInput {
    /// Horizon `N` (1..=16).
    pub horizon: usize,
    /// Sample period `T`, s (mostly 5..100 ms; sometimes hostile).
    pub period: f64,
    /// CoM height, m (mostly 0.8; sometimes hostile).
    pub height: f64,
    /// Cost weights.
    pub weights: Weights,
    /// The supports, as given to `FootstepPlan::new`.
    pub supports: Vec<Support>,
    /// Initial state `[(x, x', x''), (y, y', y'')]`.
    pub state: State,
    /// Ticks of the closed loop (1..=24).
    pub ticks: usize,
    /// Velocity changes `(tick, [dvx, dvy])`.
    pub pushes: Vec<(usize, [f64; 2])>,
    /// Options of the dense Cholesky and Gram-Schmidt paths.
    pub dense_options: SolveOptions,
}

/// How far a walking input got (tests check that the decoder reaches the solver).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum WalkReached {
    /// `FootstepPlan::new` refused the plan (the error was checked).
    PlanRefused,
    /// `MpcCache::new` refused the pendulum or weights (checked).
    CacheRefused,
    /// The loop ran.
    Solved {
        /// Ticks whose five answers were all `Ok` and checked feasible.
        ticks_ok: usize,
        /// Ticks where an exact-agreement comparison ran and held.
        compared: usize,
        /// Ticks stopped by an accepted typed error.
        refused: usize,
    },
}

fn small_or_raw(b: &mut Bytes<'_>, raw: bool, scale: f64) -> f64 {
    if raw {
        b.value()
    } else {
        b.finite() * scale
    }
}

/// Decode `data`; every input decodes to some walking problem.
///
/// Layout: `N`, a flags byte (bit 0: raw supports, bit 1: raw state, bit 2:
/// hostile period/height/weights, bit 3: first start raw, bits 4-5: dense
/// options, bit 6: pushes), the number of supports and ticks, then per
/// support centre x, y, yaw, half sizes, duration; then the state, the
/// pendulum and weights (when hostile), and the pushes.
pub fn decode_walking(data: &[u8]) -> WalkingInput {
    let mut b = Bytes::new(data);
    let horizon = 1 + usize::from(b.byte()) % 16;
    let flags = b.byte();
    let raw_supports = flags & 1 != 0;
    let raw_state = flags & 2 != 0;
    let hostile_model = flags & 4 != 0;
    let raw_first_start = flags & 8 != 0;
    let dense_options = match (flags >> 4) & 3 {
        0 => SolveOptions {
            start: Start::Cold,
            mode: Mode::Exact,
            max_iter: None,
        },
        1 => SolveOptions {
            start: Start::Cold,
            mode: Mode::AddOnly,
            max_iter: None,
        },
        2 => SolveOptions {
            start: Start::Warm,
            mode: Mode::Exact,
            max_iter: None,
        },
        _ => SolveOptions {
            start: Start::Warm,
            mode: Mode::AddOnly,
            max_iter: Some(2),
        },
    };
    let with_pushes = flags & 64 != 0;
    let count = usize::from(b.byte()) % 12;
    let ticks = 1 + usize::from(b.byte()) % 24;

    let mut supports = Vec::with_capacity(count);
    let mut start = 0.0f64;
    for i in 0..count {
        let center = [
            small_or_raw(&mut b, raw_supports, 0.2),
            small_or_raw(&mut b, raw_supports, 0.2),
        ];
        let yaw = b.value();
        let half_size = if raw_supports {
            [b.value(), b.value()]
        } else {
            // (0, 0.5] m, with an occasional hair-thin rectangle.
            [0, 1].map(|_| {
                let t = b.byte();
                if t == 255 {
                    1e-9
                } else {
                    (f64::from(t) + 1.0) / 512.0
                }
            })
        };
        let duration = if raw_supports {
            b.value()
        } else {
            // 0.02 .. 1.3 s; 0 now and then (a repeated start time).
            let t = b.byte();
            if t == 0 {
                0.0
            } else {
                f64::from(t) / 200.0
            }
        };
        let s = if i == 0 {
            if raw_first_start {
                duration
            } else {
                0.0
            }
        } else {
            start + duration
        };
        start = s;
        supports.push(Support {
            center,
            yaw,
            half_size,
            start: s,
        });
    }

    let mut state = [[0.0; 3]; 2];
    for ax in state.iter_mut() {
        for x in ax.iter_mut() {
            *x = small_or_raw(&mut b, raw_state, 0.05);
        }
    }

    let (period, height, weights) = if hostile_model {
        let period = match b.byte() % 8 {
            0 => b.value(),
            1 => 0.0,
            2 => -0.02,
            3 => f64::NAN,
            4 => f64::INFINITY,
            5 => 1e-300,
            6 => 0.5,
            _ => 0.02,
        };
        let height = match b.byte() % 6 {
            0 => b.value(),
            1 => 0.0,
            2 => f64::NAN,
            3 => 1e300,
            _ => 0.8,
        };
        let weights = Weights {
            jerk: b.value(),
            velocity: b.value(),
            position: b.value(),
        };
        (period, height, weights)
    } else {
        let period = [0.005, 0.01, 0.02, 0.02, 0.03, 0.05, 0.08, 0.1][usize::from(b.byte() % 8)];
        (period, 0.8, Weights::default())
    };

    let mut pushes = Vec::new();
    if with_pushes {
        for _ in 0..(b.byte() % 3) {
            let tick = usize::from(b.byte()) % ticks;
            pushes.push((
                tick,
                [
                    small_or_raw(&mut b, raw_state, 0.05),
                    small_or_raw(&mut b, raw_state, 0.05),
                ],
            ));
        }
    }

    WalkingInput {
        horizon,
        period,
        height,
        weights,
        supports,
        state,
        ticks,
        pushes,
        dense_options,
    }
}

/// The first rule of the plan contract (its docs and `PlanError`) that
/// `supports` breaks, checked independently of `FootstepPlan::new`.
pub fn expected_plan_error(supports: &[Support]) -> Option<PlanError> {
    let first = supports.first()?;
    if first.start != 0.0 {
        return Some(PlanError::FirstStart { start: first.start });
    }
    for (i, s) in supports.iter().enumerate() {
        let finite = s.center[0].is_finite()
            && s.center[1].is_finite()
            && s.yaw.is_finite()
            && s.start.is_finite();
        let sizes = s.half_size[0] > 0.0 && s.half_size[1] > 0.0;
        if !finite || !sizes {
            return Some(PlanError::BadSupport { index: i });
        }
        if let Some(&value) = s
            .center
            .iter()
            .chain(&s.half_size)
            .find(|x| !(x.abs() <= 1e6))
        {
            return Some(PlanError::OutOfRange { index: i, value });
        }
        if i > 0 && !(s.start > supports[i - 1].start) {
            return Some(PlanError::NotIncreasing { index: i });
        }
    }
    None
}

fn one_line(msg: &str, what: &str) {
    assert!(
        !msg.is_empty() && !msg.contains('\n'),
        "{what}: error message must be one non-empty line: {msg:?}"
    );
}

/// Target 3's body: see the module docs.
pub fn walking(data: &[u8]) -> WalkReached {
    let input = decode_walking(data);
    check_walking(&input)
}

/// The checks of [`walking`] on a decoded input.
pub fn check_walking(input: &WalkingInput) -> WalkReached {
    // Plan construction and validation.
    let expected = expected_plan_error(&input.supports);
    let plan = match FootstepPlan::new(input.supports.clone()) {
        Err(e) => {
            one_line(&e.to_string(), "FootstepPlan::new");
            match (&expected, &e) {
                (None, PlanError::Empty) if input.supports.is_empty() => {}
                (Some(PlanError::FirstStart { start: a }), PlanError::FirstStart { start: b })
                    if a.to_bits() == b.to_bits() => {}
                (Some(x), y) if x == y => {}
                _ => panic!("plan refused with {e:?}, the rules say {expected:?}"),
            }
            return WalkReached::PlanRefused;
        }
        Ok(p) => p,
    };
    assert!(
        expected.is_none(),
        "plan accepted but breaks a rule: {expected:?}"
    );
    assert!(!input.supports.is_empty(), "an empty plan was accepted");
    let json = serde_json::to_string(&plan).expect("a validated plan serialises");
    let back = FootstepPlan::from_json(&json)
        .unwrap_or_else(|e| panic!("a validated plan does not read back from {json}: {e}"));
    assert_eq!(back, plan, "plan changed through JSON");

    // Offline cache.
    let lipm = Lipm {
        period: input.period,
        height: input.height,
        gravity: lmpc_walking::model::GRAVITY,
    };
    let cache = match MpcCache::new(lipm, input.horizon, input.weights) {
        Err(e) => {
            one_line(&e.to_string(), "MpcCache::new");
            let bad_dims = !(lipm.period > 0.0) || !(lipm.height > 0.0);
            match e {
                CacheError::BadDimensions => {
                    assert!(bad_dims, "BadDimensions for period {lipm:?}")
                }
                CacheError::NotPositiveDefinite => {
                    let w = input.weights;
                    // Q' = a I + b P_vu'P_vu + c P_pu'P_pu is positive
                    // definite for a > 0, b, c >= 0 and a sane pendulum.
                    let sane = w.jerk > 0.0
                        && w.jerk.is_finite()
                        && w.velocity >= 0.0
                        && w.velocity <= 1e6
                        && w.position >= 0.0
                        && w.position <= 1e6
                        && w.jerk >= 1e-6
                        && (1e-3..=1.0).contains(&lipm.period)
                        && (1e-2..=1e2).contains(&lipm.height);
                    assert!(!sane, "Q' refused for {w:?}, {lipm:?}");
                }
                CacheError::BadPendulum { field, value } => {
                    let v = match field {
                        "period" => lipm.period,
                        "height" => lipm.height,
                        _ => lipm.gravity,
                    };
                    assert!(v.to_bits() == value.to_bits());
                    let (lo, hi) = match field {
                        "period" => lmpc_walking::cache::PERIOD_RANGE,
                        "height" => lmpc_walking::cache::HEIGHT_RANGE,
                        _ => lmpc_walking::cache::GRAVITY_RANGE,
                    };
                    assert!(!(lo <= v && v <= hi), "{e}");
                }
                CacheError::BadWeights { field, value } => {
                    let w = input.weights;
                    let v = match field {
                        "jerk" => w.jerk,
                        "velocity" => w.velocity,
                        _ => w.position,
                    };
                    assert!(v.to_bits() == value.to_bits());
                    let (lo, hi) = if field == "jerk" {
                        lmpc_walking::cache::JERK_WEIGHT_RANGE
                    } else {
                        (0.0, lmpc_walking::cache::MAX_TRACKING_WEIGHT)
                    };
                    assert!(!(lo <= v && v <= hi), "{e}");
                }
                CacheError::NonFinite { .. } => {}
            }
            return WalkReached::CacheRefused;
        }
        Ok(c) => Arc::new(c),
    };
    for (name, m) in [("gamma", &cache.gamma), ("lq", &cache.lq), ("r", &cache.r)] {
        assert!(
            m.as_slice().iter().all(|x| x.is_finite()),
            "cache accepted with a non-finite {name} ({lipm:?}, {:?})",
            input.weights
        );
    }
    run_loop(input, &plan, &cache)
}

/// One of the five solvers of a tick.
enum Walker {
    Structured(StructuredMpc),
    Cholesky(CholeskyMpc),
    GramSchmidt(GramSchmidtMpc),
}

impl Walker {
    fn solve(
        &mut self,
        table: &PlanTable,
        tick: usize,
        state: &State,
    ) -> Result<TickOutput, SolveError> {
        match self {
            Walker::Structured(s) => s.solve(table, tick, state),
            Walker::Cholesky(s) => s.solve(table, tick, state),
            Walker::GramSchmidt(s) => s.solve(table, tick, state),
        }
    }

    /// The solver's claimed ZMP trajectory with the scale of its
    /// computation: structured from its row values, dense forward from its
    /// jerks (`Z = P_zs x + P_zu U`).
    fn trajectory(
        &self,
        cache: &MpcCache,
        table: &PlanTable,
        tick: usize,
        state: &State,
    ) -> ([Vec<f64>; 2], [Vec<f64>; 2]) {
        let n = cache.n;
        match self {
            Walker::Structured(s) => {
                let z = s.zmp_trajectory(table, tick);
                let scale = [0, 1].map(|ax| z[ax].iter().map(|v| v.abs()).collect());
                (z, scale)
            }
            Walker::Cholesky(s) => forward(cache, state, s.jerks(), n),
            Walker::GramSchmidt(s) => forward(cache, state, s.jerks(), n),
        }
    }

    fn horizon(&self, table: &PlanTable, tick: usize, state: &State) -> Horizon {
        match self {
            Walker::Structured(s) => s.horizon(table, tick, state),
            Walker::Cholesky(s) => s.horizon().clone(),
            Walker::GramSchmidt(s) => s.horizon().clone(),
        }
    }
}

/// `Z = P_zs x + P_zu U` per axis, with the sums of absolute terms.
fn forward(cache: &MpcCache, state: &State, u: &[f64], n: usize) -> ([Vec<f64>; 2], [Vec<f64>; 2]) {
    let mut z = [vec![0.0; n], vec![0.0; n]];
    let mut scale = [vec![0.0; n], vec![0.0; n]];
    for ax in 0..2 {
        let x = &state[ax];
        let u = &u[ax * n..(ax + 1) * n];
        for k in 0..n {
            let zs = cache.pred.zs.row(k);
            let (mut v, mut s) = (0.0, 0.0);
            for j in 0..3 {
                v += zs[j] * x[j];
                s += (zs[j] * x[j]).abs();
            }
            for j in 0..=k {
                let t = cache.pred.zu.row(k)[j] * u[j];
                v += t;
                s += t.abs();
            }
            z[ax][k] = v;
            scale[ax][k] = s;
        }
    }
    (z, scale)
}

/// Largest scaled violation of the horizon's rows by `z`: per row,
/// `viol / (1 + |bound| + |a| scale_x + |b| scale_y)`; NaN counts as infinite.
fn scaled_violation(hz: &Horizon, z: &[Vec<f64>; 2], scale: &[Vec<f64>; 2]) -> (f64, usize) {
    let mut worst = (0.0f64, 0);
    for r in 0..2 * hz.len() {
        let k = r / 2;
        let (a, b) = (hz.dx[r], hz.dy[r]);
        let val = a * z[0][k] + b * z[1][k];
        for (viol, bound) in [(hz.lo[r] - val, hz.lo[r]), (val - hz.hi[r], hz.hi[r])] {
            if !bound.is_finite() {
                continue;
            }
            let s = 1.0 + bound.abs() + a.abs() * scale[0][k] + b.abs() * scale[1][k];
            let rel = if viol.is_nan() {
                f64::INFINITY
            } else {
                viol / s
            };
            if rel > worst.0 {
                worst = (rel, r);
            }
        }
    }
    worst
}

fn run_loop(input: &WalkingInput, plan: &FootstepPlan, cache: &Arc<MpcCache>) -> WalkReached {
    let n = cache.n;
    let lipm = cache.lipm;
    let table = PlanTable::new(plan, lipm.period, input.ticks + n + 2);
    let exact_cold = SolveOptions {
        start: Start::Cold,
        mode: Mode::Exact,
        max_iter: None,
    };
    let specs: [(&str, SolveOptions); 5] = [
        ("structured-cold-exact", exact_cold),
        (
            "structured-warm-exact",
            SolveOptions {
                start: Start::Warm,
                ..exact_cold
            },
        ),
        (
            "structured-warm-2iter",
            SolveOptions {
                start: Start::Warm,
                mode: Mode::AddOnly,
                max_iter: Some(2),
            },
        ),
        ("cholesky", input.dense_options),
        ("gram-schmidt", input.dense_options),
    ];
    let mut walkers: Vec<Walker> = specs
        .iter()
        .enumerate()
        .map(|(i, (_, o))| match i {
            0..=2 => Walker::Structured(StructuredMpc::new(cache.clone(), *o)),
            3 => Walker::Cholesky(CholeskyMpc::new(cache.clone(), *o)),
            _ => Walker::GramSchmidt(GramSchmidtMpc::new(cache.clone(), *o)),
        })
        .collect();

    // Where an error is legitimate: bounds in the plan that are not finite,
    // or a state that is not finite or so large that f64 overflows.
    let bounds_finite = (0..table.samples()).all(|j| {
        let r = table.rows_at(j);
        r.lo.iter().chain(&r.hi).all(|x| x.is_finite())
    });
    let plan_scale = plan
        .supports()
        .iter()
        .flat_map(|s| s.center.iter().chain(&s.half_size))
        .fold(0.0f64, |a, x| a.max(x.abs()));
    // Well-scaled: where exact answers must agree with each other.
    let tame_plan = plan_scale <= 1e3
        && plan
            .supports()
            .iter()
            .all(|s| s.half_size[0].min(s.half_size[1]) >= 1e-3)
        && lipm.period >= 1e-3
        && lipm.period * n as f64 <= 2.0
        && input.weights == Weights::default()
        && lipm.height == 0.8;

    let mut state = input.state;
    let (mut ticks_ok, mut compared, mut refused) = (0, 0, 0);
    for tick in 0..input.ticks {
        for (t, dv) in &input.pushes {
            if *t == tick {
                state[0][1] += dv[0];
                state[1][1] += dv[1];
            }
        }
        let state_mag = state.iter().flatten().fold(0.0f64, |a, x| a.max(x.abs()));
        let state_ok = state.iter().flatten().all(|x| x.is_finite()) && state_mag <= 1e100;
        // Beyond a physical range (1e6 m, m/s, m/s^2) a typed error is an
        // acceptable answer too; an `Ok` must still be feasible.
        let error_allowed = !state_ok || state_mag > 1e6 || !bounds_finite || plan_scale > 1e6;
        let mut outs: Vec<Option<TickOutput>> = Vec::with_capacity(walkers.len());
        let mut zs: Vec<Option<[Vec<f64>; 2]>> = Vec::with_capacity(walkers.len());
        let mut stop = false;
        for (w, (name, opts)) in walkers.iter_mut().zip(&specs) {
            let tag = format!("{name} ({opts:?}) tick {tick}");
            match w.solve(&table, tick, &state) {
                Err(e) => {
                    one_line(&e.to_string(), &tag);
                    assert!(
                        error_allowed,
                        "{tag}: refused a finite, well-formed QP with {e:?} (state {state:?})"
                    );
                    outs.push(None);
                    zs.push(None);
                    stop = true;
                }
                Ok(out) => {
                    assert!(
                        matches!(out.status, Status::Optimal | Status::IterationLimit),
                        "{tag}: status {:?}",
                        out.status
                    );
                    if let Some(k) = opts.max_iter {
                        assert!(out.iterations <= k, "{tag}: {} iterations", out.iterations);
                    }
                    assert!(out.active <= 2 * n, "{tag}: {} active rows", out.active);
                    assert!(
                        out.jerk.iter().all(|j| j.is_finite()),
                        "{tag}: Ok with a non-finite jerk {:?} (state {state:?})",
                        out.jerk
                    );
                    // The closed-loop ZMP after this jerk, inside the next support.
                    let rows = table.rows_at(tick + 1);
                    for ax in 0..2 {
                        let next = lipm.step(&state[ax], out.jerk[ax]);
                        assert!(
                            next.iter().all(|x| x.is_finite()) || !state_ok,
                            "{tag}: the jerk {:?} overflows the state",
                            out.jerk
                        );
                    }
                    let next = [
                        lipm.step(&state[0], out.jerk[0]),
                        lipm.step(&state[1], out.jerk[1]),
                    ];
                    let zmp = [lipm.zmp(&next[0]), lipm.zmp(&next[1])];
                    let mag = |x: &[f64; 3], u: f64| {
                        let t = lipm.period;
                        let hg = lipm.height / lipm.gravity;
                        x[0].abs()
                            + t * x[1].abs()
                            + (t * t / 2.0 + hg) * x[2].abs()
                            + (t * t * t / 6.0 + hg * t) * u.abs()
                    };
                    let scale = 1.0
                        + rows
                            .lo
                            .iter()
                            .chain(&rows.hi)
                            .fold(0.0f64, |a, x| a.max(x.abs()))
                        + mag(&state[0], out.jerk[0])
                        + mag(&state[1], out.jerk[1]);
                    let v = rows.violation(zmp);
                    assert!(
                        v <= ZMP_TOL * scale || (!bounds_finite && v.is_nan()),
                        "{tag}: closed-loop ZMP {zmp:?} outside the support by {v:e} (scale {scale:e})"
                    );
                    // The whole predicted trajectory.
                    let (z, zscale) = w.trajectory(cache, &table, tick, &state);
                    let hz = w.horizon(&table, tick, &state);
                    let (viol, r) = scaled_violation(&hz, &z, &zscale);
                    assert!(
                        viol <= ZMP_TOL,
                        "{tag}: predicted ZMP violates row {r} by {viol:e} (scaled)"
                    );
                    outs.push(Some(out));
                    zs.push(Some(z));
                }
            }
        }
        if stop {
            refused += 1;
            break;
        }
        ticks_ok += 1;

        // Exact answers agree (unique minimiser of a strictly convex QP).
        if tame_plan && state_mag <= 10.0 {
            let reference = zs[0].as_ref().expect("all Ok");
            let zmax = reference
                .iter()
                .flatten()
                .fold(0.0f64, |a, x| a.max(x.abs()));
            for (i, (name, opts)) in specs.iter().enumerate().skip(1) {
                let exact = opts.mode == Mode::Exact && opts.max_iter.is_none();
                if !exact || outs[i].map(|o| o.status) != Some(Status::Optimal) {
                    continue;
                }
                let z = zs[i].as_ref().expect("all Ok");
                for ax in 0..2 {
                    for k in 0..n {
                        let d = (z[ax][k] - reference[ax][k]).abs();
                        assert!(
                            d <= AGREE_TOL * (1.0 + zmax),
                            "{name} tick {tick}: ZMP[{ax}][{k}] = {} but the structured cold exact one is {}",
                            z[ax][k],
                            reference[ax][k]
                        );
                    }
                }
            }
            compared += 1;
        }

        // Advance the closed loop with the structured cold exact jerk.
        let jerk = outs[0].expect("all Ok").jerk;
        for ax in 0..2 {
            state[ax] = lipm.step(&state[ax], jerk[ax]);
        }
    }
    WalkReached::Solved {
        ticks_ok,
        compared,
        refused,
    }
}
