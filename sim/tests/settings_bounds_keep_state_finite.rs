//! Every configuration validation accepts keeps every observation, reward and dt_min finite under any actions in [0, 1], in all three scenarios, at and near the documented bounds.
//!
//! Configurations: each bound's extreme in turn (the rest at defaults), the
//! corners of the derived limits (fastest, stiffest, widest, slowest
//! worlds), and random combinations of extremes (property test). Whatever
//! validation refuses is skipped; the deterministic part checks that most
//! extremes are accepted, so the test cannot pass by refusing everything.

use proptest::prelude::*;
use uavsim::validate::{Bound, Derived, BOUNDS, MAX_ANGULAR_ACCEL, MAX_THRUST_ACCEL};
use uavsim::{Batch, BatchOptions, Outcome, Role, Scenario, SimConfig};

const STEPS: usize = 300;

fn with(cfg: &SimConfig, settings: &[(String, String)]) -> Option<SimConfig> {
    cfg.with_overrides(settings.iter().map(|(k, v)| (k.as_str(), v.as_str())))
        .ok()
}

fn range(min: f64, max: f64) -> String {
    format!("{{\"min\": {min:e}, \"max\": {max:e}}}")
}

/// True for the paths whose value is a `{min, max}` range.
fn is_range(path: &str) -> bool {
    SimConfig::default()
        .to_json()
        .parse::<serde_json::Value>()
        .unwrap()
        .pointer(&format!("/{}", path.replace('.', "/")))
        .is_some_and(|v| v.is_object())
}

/// A value for `path` as JSON (`substeps` takes a whole number, not `1e0`).
fn value(path: &str, v: f64) -> String {
    if path == "substeps" {
        format!("{}", v.round())
    } else {
        format!("{v:e}")
    }
}

/// The settings that put one bound at an extreme.
fn extremes(b: &Bound) -> Vec<(String, String)> {
    let p = b.path.to_string();
    if is_range(b.path) {
        vec![
            (p.clone(), range(b.min, b.min)),
            (p.clone(), range(b.max, b.max)),
            (p, range(b.min, b.max)),
        ]
    } else {
        vec![(p.clone(), value(b.path, b.min)), (p, value(b.path, b.max))]
    }
}

/// Steps `cfg` in `scenario` with actions from `seed` and checks every output.
fn run(cfg: &SimConfig, scenario: Scenario, seed: u64, pilot_interceptor: bool) {
    let mut opts = BatchOptions::new(scenario, 2, seed);
    if pilot_interceptor && scenario == Scenario::Intercept {
        opts.agent_roles = vec![Role::Evader];
    }
    let mut batch = Batch::new(cfg.clone(), opts).expect("validated config");
    batch.reset(None, None).unwrap();
    let roles = batch.agent_roles();
    let mut x = seed | 1;
    let mut next = move || {
        // xorshift64: cheap actions in [0, 1], extremes included.
        x ^= x << 13;
        x ^= x >> 7;
        x ^= x << 17;
        match x % 8 {
            0 => 0.0,
            1 => 1.0,
            _ => (x >> 11) as f64 / (1u64 << 53) as f64,
        }
    };
    for step in 0..STEPS {
        let acts: Vec<Vec<f64>> = roles
            .iter()
            .map(|_| (0..4).map(|_| next()).collect())
            .collect();
        let refs: Vec<&[f64]> = acts.iter().map(Vec::as_slice).collect();
        batch.step(&refs).unwrap();
        for r in batch.roles() {
            let ok = batch.observations(*r).iter().all(|v| v.is_finite())
                && batch.rewards(*r).iter().all(|v| v.is_finite())
                && batch.dt_min(*r).iter().all(|v| v.is_finite() && *v >= 0.0);
            assert!(
                ok,
                "{scenario} {r} step {step}: obs {:?} reward {:?} dt_min {:?}\n{}",
                batch.observations(*r),
                batch.rewards(*r),
                batch.dt_min(*r),
                cfg.to_json()
            );
        }
        // Validation alone suffices: `World::step`'s blown-up fallback, which
        // ends an episode out of bounds with the UAV restored inside, never fires.
        for (i, outcome) in batch.outcomes().iter().enumerate() {
            let w = batch.world(i).unwrap();
            let a = &cfg.arena;
            let inside = |u: &uavsim::dynamics::UavState| {
                u.x >= a.x.min && u.x <= a.x.max && u.h >= a.h.min && u.h <= a.h.max
            };
            let blown = match outcome {
                Outcome::EvaderOutOfBounds => inside(w.uav(Role::Evader)),
                Outcome::InterceptorOutOfBounds => {
                    scenario == Scenario::Evade || inside(w.uav(Role::Interceptor))
                }
                _ => false,
            };
            assert!(
                !blown,
                "{scenario} step {step}: state blew up\n{}",
                cfg.to_json()
            );
        }
    }
}

fn run_all(cfg: &SimConfig, seed: u64) {
    for scenario in [Scenario::FlyToPoint, Scenario::Evade, Scenario::Intercept] {
        run(cfg, scenario, seed, seed % 2 == 0);
    }
}

fn s(k: &str, v: impl ToString) -> (String, String) {
    (k.to_string(), v.to_string())
}

/// Hand-made corners of the derived limits: the fastest, stiffest, widest
/// and slowest worlds validation accepts.
fn corners() -> Vec<Vec<(String, String)>> {
    let d = Derived::of(&SimConfig::default());
    let m = 5.0;
    vec![
        // No drag, thrust and angular accelerations at their limits, long
        // periods, one sub-step, fast spawns and a fast scripted interceptor.
        vec![
            s("uav.drag_area", 0),
            s(
                "uav.max_thrust_sea_level",
                0.999 * MAX_THRUST_ACCEL * m / 2.0,
            ),
            s(
                "uav.inertia",
                0.5 * 0.999 * MAX_THRUST_ACCEL * m / 2.0 / MAX_ANGULAR_ACCEL * 1.001,
            ),
            s("control_period", 1),
            s("substeps", 1),
            s("omega_limit", 1e4),
            s("spawn.speed", range(0.0, 1e3)),
            s("spawn.target_speed", range(1e3, 1e3)),
            s("spawn.beta_deg", range(-360.0, 360.0)),
            s("evade.speed", range(1e4, 1e4)),
            s("evade.lateral_accel", range(1e5, 1e5)),
            s("evade.spawn_factor", 1e3),
            s("evade.pn_gain", 1e3),
            s("evade.guidance", "proportional_navigation"),
            s("intercept.speed_ratio", 1e3),
            s("time_limit.cap", 1e6),
            s("time_limit.factor", 1e3),
            s("time_limit.margin", 1e6),
            s("dt_min.bound", "thrust"),
        ],
        // Drag as stiff as allowed for one 1 s sub-step.
        vec![
            s("control_period", 1),
            s("substeps", 1),
            // 2 h sqrt(A k) = 0.999 * 2 with h = 1 s, k = CxS rho0 / (2 m).
            s(
                "uav.drag_area",
                0.999f64.powi(2) / ((d.thrust_accel + 9.80665) * 1.225 / (2.0 * m)),
            ),
        ],
        // Heavy drag, resolved by many short sub-steps, and fast spawns.
        vec![
            s("uav.drag_area", 1e3),
            s("uav.mass", 1e5),
            s("uav.max_thrust_sea_level", 1e7),
            s("uav.inertia", 1e6),
            s("control_period", 1e-2),
            s("substeps", 1000),
            s("spawn.speed", range(1e3, 1e3)),
        ],
        // The widest arena and spawn box, no lapse (so any height is ISA-valid).
        vec![
            s("atmosphere.lapse_rate", 0),
            s("arena.x", range(-1e7, 1e7)),
            s("arena.h", range(-1e7, 1e7)),
            s("spawn.x", range(-1e7, 1e7)),
            s("spawn.h", range(-1e7, 1e7)),
            s("l_stop", 1e6),
            s("intercept.spawn_radius", 1e7),
            s("evade.min_spawn_distance", 1e6),
            s("intercept_radius", 1e-3),
        ],
        // Dense air below sea level, thin air near the ISA limit.
        vec![
            s("arena.h", range(-3e4, 4.3e4)),
            s("spawn.h", range(-3e4, 4.3e4)),
        ],
        // The slowest, lightest, weakest world.
        vec![
            s("uav.mass", 1e-3),
            s("uav.max_thrust_sea_level", 1e-3),
            s("uav.inertia", 1e-6),
            s("uav.arm", 1e-3),
            s("uav.drag_area", 0),
            s("atmosphere.gravity", 1e3),
            s("control_period", 1e-4),
            s("evade.speed", range(0.1, 0.1)),
            s("evade.lateral_accel", range(1e-2, 1e-2)),
            s("dt_min.v_max", 1e-2),
            s("dt_min.a_max", 1e-2),
            s("terminal_bonus.speed_floor", 1e-3),
            s("terminal_bonus.dt_min_floor", 1e-4),
            s("terminal_bonus.ratio_cap", 1e3),
            s("terminal_bonus.scale", 1e6),
            s("penalty", 1e6),
            s("l_stop", 1e-3),
            s("intercept_radius", 1e-3),
        ],
    ]
}

#[test]
fn each_bound_at_its_extreme_and_each_corner_stays_finite() {
    let base = SimConfig::default();
    let (mut tried, mut accepted) = (0, 0);
    for b in BOUNDS {
        for setting in extremes(b) {
            tried += 1;
            if let Some(cfg) = with(&base, std::slice::from_ref(&setting)) {
                accepted += 1;
                run_all(&cfg, accepted);
            }
        }
    }
    // Cross-setting checks refuse some single extremes (a 1 g UAV with 42 N
    // of thrust), but most must pass on their own.
    assert!(
        accepted * 10 >= tried * 7,
        "only {accepted} of {tried} extremes accepted"
    );
    for (i, corner) in corners().iter().enumerate() {
        let cfg = base
            .with_overrides(corner.iter().map(|(k, v)| (k.as_str(), v.as_str())))
            .unwrap_or_else(|e| panic!("corner {i} refused: {e}"));
        run_all(&cfg, 100 + i as u64);
    }
}

/// One setting near a bound: an extreme itself or a log-uniform value between.
fn near_bound() -> impl Strategy<Value = (String, String)> {
    (0..BOUNDS.len(), 0u8..4, 0.0f64..=1.0).prop_map(|(i, kind, t)| {
        let b = &BOUNDS[i];
        let between = if b.min > 0.0 {
            (b.min.ln() + t * (b.max.ln() - b.min.ln())).exp()
        } else {
            b.min + t * (b.max - b.min)
        };
        let v = match kind {
            0 => b.min,
            1 => b.max,
            _ => between,
        };
        if is_range(b.path) {
            (b.path.to_string(), range(v.min(between), v.max(between)))
        } else {
            (b.path.to_string(), value(b.path, v))
        }
    })
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 64, ..ProptestConfig::default() })]

    #[test]
    fn random_combinations_of_extremes_stay_finite(
        settings in proptest::collection::vec(near_bound(), 1..6),
        seed in any::<u64>(),
    ) {
        if let Some(cfg) = with(&SimConfig::default(), &settings) {
            run_all(&cfg, seed);
        }
    }
}
