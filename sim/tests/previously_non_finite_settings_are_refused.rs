//! Every setting found to pass the old validation yet give NaN or infinite observations, rewards or dt_min is now refused, with its dotted path named.
//!
//! Found by trying each numeric setting at 1e-300 ... 1e308 and stepping
//! every scenario. Six kinds:
//! 1. too small a mass (`uav.mass = 1e-300`): the accelerations overflow;
//! 2. too much thrust or lever (`uav.max_thrust_sea_level`, `uav.arm`);
//! 3. drag too stiff for RK4 (`uav.drag_area`, `atmosphere.rho0`), the
//!    integrator overshooting into inf;
//! 4. an atmosphere that overflows (`atmosphere.gravity`, and
//!    `atmosphere.exponent`, whose density series turns into inf * 0);
//! 5. speeds whose squares overflow (`spawn.speed`, `spawn.target_speed`,
//!    `evade.speed`, `intercept.speed_ratio`);
//! 6. spawn distances that overflow (`evade.min_spawn_distance`).
//!
//! Within the new per-setting bounds, combinations that would still blow up
//! are refused by the derived limits (thrust and angular acceleration, drag
//! stiffness). Should a case be accepted again, the test says what stepping
//! it produces.

use uavsim::{Batch, BatchOptions, Scenario, SimConfig};

/// The first non-finite output of a short run of `cfg`, if any.
fn first_non_finite(cfg: &SimConfig) -> Option<String> {
    for scenario in [Scenario::FlyToPoint, Scenario::Evade, Scenario::Intercept] {
        let mut b = Batch::new(cfg.clone(), BatchOptions::new(scenario, 2, 1)).ok()?;
        b.reset(None, None).ok()?;
        let acts = vec![vec![0.9, 0.2, 0.2, 0.9]; b.agent_roles().len()];
        let refs: Vec<&[f64]> = acts.iter().map(Vec::as_slice).collect();
        for step in 0..50 {
            for r in b.roles() {
                let bad = b
                    .observations(*r)
                    .iter()
                    .chain(b.rewards(*r))
                    .chain(b.dt_min(*r));
                if bad.clone().any(|v| !v.is_finite()) {
                    return Some(format!("{scenario} {r} step {step}"));
                }
            }
            b.step(&refs).ok()?;
        }
    }
    None
}

fn assert_refused(path: &str, value: &str, field: &str) {
    match SimConfig::default().with_overrides([(path, value)]) {
        Err(e) => assert_eq!(e.field, field, "{path} = {value}: {e}"),
        Ok(cfg) => panic!(
            "{path} = {value} accepted; stepping it gives {}",
            first_non_finite(&cfg).unwrap_or_else(|| "only finite values".into())
        ),
    }
}

#[test]
fn values_outside_the_bounds_are_refused() {
    for (path, value, field) in [
        ("uav.mass", "1e-300", "uav.mass"),
        ("uav.mass", "1e-9", "uav.mass"),
        (
            "uav.max_thrust_sea_level",
            "1e9",
            "uav.max_thrust_sea_level",
        ),
        ("uav.arm", "1e308", "uav.arm"),
        ("uav.drag_area", "1e9", "uav.drag_area"),
        ("atmosphere.rho0", "1e9", "atmosphere.rho0"),
        ("atmosphere.gravity", "1e9", "atmosphere.gravity"),
        ("atmosphere.exponent", "1e300", "atmosphere.exponent"),
        ("spawn.speed.max", "1e9", "spawn.speed.max"),
        ("spawn.target_speed.max", "1e300", "spawn.target_speed.max"),
        ("evade.speed.max", "1e300", "evade.speed.max"),
        ("intercept.speed_ratio", "1e300", "intercept.speed_ratio"),
        (
            "evade.min_spawn_distance",
            "1e300",
            "evade.min_spawn_distance",
        ),
    ] {
        assert_refused(path, value, field);
    }
}

#[test]
fn combinations_within_the_bounds_that_blow_up_are_refused() {
    for (path, value, field) in [
        // 2 x 42 N on 1 g: 84,000 m/s^2.
        ("uav.mass", "1e-3", "uav.max_thrust_sea_level"),
        (
            "uav.max_thrust_sea_level",
            "1e7",
            "uav.max_thrust_sea_level",
        ),
        // RK4 overshoots: 2 h sqrt(A k) far above 2.
        ("uav.drag_area", "1e3", "uav.drag_area"),
    ] {
        assert_refused(path, value, field);
    }
}
