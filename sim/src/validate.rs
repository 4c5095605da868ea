//! What makes a configuration valid: the bounds of every numeric setting
//! ([`BOUNDS`]), the limits on quantities derived from several settings
//! ([`Derived`]) and the spawn geometry, all checked by
//! [`SimConfig::validate`].
//!
//! The bounds are generous (the defaults sit orders of magnitude inside
//! them) but tight enough that no combination inside them makes a world
//! that cannot sample its start, or a state, observation, reward or dt_min
//! that is not finite. `docs/settings.md` lists them for users.

use serde_json::Value;

use crate::atmosphere;
use crate::config::{AccelBound, Range, SimConfig};
use crate::error::ConfigError;

/// The closed interval a numeric setting must lie in; for a range setting
/// (`{min, max}`), the interval both its ends must lie in.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Bound {
    /// Dotted path of the setting.
    pub path: &'static str,
    /// Least allowed value.
    pub min: f64,
    /// Greatest allowed value.
    pub max: f64,
}

const fn b(path: &'static str, min: f64, max: f64) -> Bound {
    Bound { path, min, max }
}

/// The bounds of every numeric setting, in the order they are checked.
///
/// Settings that must be positive have a small positive floor rather than an
/// open interval, so a bound always reads as `[min, max]`.
pub const BOUNDS: &[Bound] = &[
    b("uav.mass", 1e-3, 1e5),
    b("uav.inertia", 1e-6, 1e6),
    b("uav.drag_area", 0.0, 1e3),
    b("uav.arm", 1e-3, 1e2),
    b("uav.max_thrust_sea_level", 1e-3, 1e7),
    b("atmosphere.rho0", 1e-6, 1e3),
    b("atmosphere.t0", 1.0, 1e4),
    b("atmosphere.lapse_rate", 0.0, 1.0),
    b("atmosphere.exponent", 0.0, 100.0),
    b("atmosphere.gravity", 0.0, 1e3),
    b("control_period", 1e-4, 1.0),
    b("substeps", 1.0, 1000.0),
    b("arena.x", -1e7, 1e7),
    b("arena.h", -1e7, 1e7),
    b("omega_limit", 0.1, 1e4),
    b("l_stop", 1e-3, 1e6),
    b("intercept_radius", 1e-3, 1e6),
    b("penalty", 0.0, 1e6),
    b("dt_min.v_max", 1e-2, 1e5),
    b("dt_min.a_max", 1e-2, 1e6),
    b("terminal_bonus.scale", 0.0, 1e6),
    b("terminal_bonus.speed_floor", 1e-3, 1e3),
    b("terminal_bonus.dt_min_floor", 1e-4, 1e3),
    b("terminal_bonus.ratio_cap", 1e-3, 1e3),
    b("terminal_bonus.speed_scale", 1e-3, 1e4),
    b("time_limit.factor", 0.0, 1e3),
    b("time_limit.margin", 0.0, 1e6),
    b("time_limit.cap", 1e-3, 1e6),
    b("spawn.x", -1e7, 1e7),
    b("spawn.h", -1e7, 1e7),
    b("spawn.speed", 0.0, 1e3),
    b("spawn.beta_deg", -360.0, 360.0),
    b("spawn.omega", -1e4, 1e4),
    b("spawn.target_speed", 0.0, 1e3),
    b("evade.speed", 0.1, 1e4),
    b("evade.lateral_accel", 1e-2, 1e5),
    b("evade.lead", 0.0, 1.0),
    b("evade.dead_zone_deg", 0.0, 179.0),
    b("evade.spawn_factor", 1e-3, 1e3),
    b("evade.min_spawn_distance", 0.0, 1e6),
    b("evade.pn_gain", 1e-3, 1e3),
    b("intercept.spawn_radius", 1e-3, 1e7),
    b("intercept.speed_ratio", 0.0, 1e3),
    b("intercept.arrival_penalty", 0.0, 1e6),
];

/// The bound of the setting at `path` (a range's own path for its ends).
pub fn bound(path: &str) -> Option<&'static Bound> {
    BOUNDS.iter().find(|b| b.path == path)
}

/// Largest thrust acceleration 2 Fmax(H) / m anywhere in the arena, m/s^2
/// (about 1000 g).
pub const MAX_THRUST_ACCEL: f64 = 1e4;
/// Largest angular acceleration h Fmax(H) / Iz anywhere in the arena, rad/s^2.
pub const MAX_ANGULAR_ACCEL: f64 = 1e5;
/// Largest air density anywhere in the arena, as a multiple of rho0.
pub const MAX_DENSITY_RATIO: f64 = 1e3;
/// Largest drag stiffness 2 h k v (see [`Derived::drag_stiffness`]); RK4
/// is stable up to 2.785 on the negative real axis.
pub const MAX_DRAG_STIFFNESS: f64 = 2.0;
/// Most control periods an episode may last (its step counter is a u32).
pub const MAX_EPISODE_STEPS: f64 = 1e9;

/// Quantities of several settings that validation bounds. All are taken at
/// the bottom of the arena, where the air is densest (lapse rates are >= 0).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Derived {
    /// rho(H_min) / rho0.
    pub density_ratio: f64,
    /// 2 Fmax(H_min) / m, m/s^2.
    pub thrust_accel: f64,
    /// h Fmax(H_min) / Iz, rad/s^2.
    pub angular_accel: f64,
    /// 2 h_sub k max(v0, v_t): the drag's stiffness per RK4 sub-step, with
    /// h_sub = control_period / substeps, k = CxS rho(H_min) / (2 m), v0 the
    /// fastest spawn speed and v_t = sqrt((2 Fmax / m + g) / k) the terminal
    /// speed (no state in the arena flies faster than both). Above RK4's
    /// stability limit the integrator overshoots into inf and NaN.
    pub drag_stiffness: f64,
    /// time_limit.cap / control_period.
    pub episode_steps: f64,
}

impl Derived {
    /// The derived quantities of `cfg` (meaningful once its own bounds hold).
    pub fn of(cfg: &SimConfig) -> Self {
        let (u, a) = (&cfg.uav, &cfg.atmosphere);
        let bottom = cfg.arena.h.min;
        let density_ratio = atmosphere::density_ratio(a, bottom);
        let fmax = u.max_thrust_sea_level * atmosphere::thrust_ratio(a, bottom);
        let thrust_accel = 2.0 * fmax / u.mass;
        let k = u.drag_area * a.rho0 * density_ratio / (2.0 * u.mass);
        let h_sub = cfg.control_period / f64::from(cfg.substeps);
        // k v_t = sqrt(A k); written so that k = 0 gives 0, not 0 * inf.
        let rate = (k * cfg.spawn.speed.max).max(((thrust_accel + a.gravity) * k).sqrt());
        Self {
            density_ratio,
            thrust_accel,
            angular_accel: u.arm * fmax / u.inertia,
            drag_stiffness: 2.0 * h_sub * rate,
            episode_steps: cfg.time_limit.cap / cfg.control_period,
        }
    }
}

/// A number for an error message: powers of ten as `1e5`, others plainly.
fn num(v: f64) -> String {
    if v != 0.0 && v.is_finite() && (v.abs() >= 1e5 || v.abs() < 1e-2) {
        format!("{v:e}")
    } else {
        format!("{v}")
    }
}

fn err(path: &str, reason: impl Into<String>) -> Result<(), ConfigError> {
    Err(ConfigError::new(path, reason))
}

/// `v` within `[min, max]` (false for NaN).
fn within(v: f64, min: f64, max: f64) -> bool {
    v >= min && v <= max
}

fn check_number(path: &str, v: Option<f64>, bound: &Bound) -> Result<(), ConfigError> {
    match v {
        Some(v) if within(v, bound.min, bound.max) => Ok(()),
        // serde writes NaN and infinities as null.
        got => err(
            path,
            format!(
                "must lie within [{}, {}], got {}",
                num(bound.min),
                num(bound.max),
                got.map_or_else(|| "a non-finite value".to_string(), num)
            ),
        ),
    }
}

fn lookup<'a>(tree: &'a Value, path: &str) -> Option<&'a Value> {
    path.split('.').try_fold(tree, |node, key| node.get(key))
}

fn check_bounds(cfg: &SimConfig) -> Result<(), ConfigError> {
    let tree = serde_json::to_value(cfg).map_err(|e| ConfigError::new("", e.to_string()))?;
    for bound in BOUNDS {
        let node = lookup(&tree, bound.path)
            .ok_or_else(|| ConfigError::new(bound.path, "missing from the configuration"))?;
        if node.is_object() {
            for end in ["min", "max"] {
                let path = format!("{}.{end}", bound.path);
                check_number(&path, node.get(end).and_then(Value::as_f64), bound)?;
            }
            let range: Range = serde_json::from_value(node.clone())
                .map_err(|e| ConfigError::new(bound.path, e.to_string()))?;
            range.validate(bound.path)?;
        } else {
            check_number(bound.path, node.as_f64(), bound)?;
        }
    }
    Ok(())
}

fn check_derived(cfg: &SimConfig) -> Result<(), ConfigError> {
    let d = Derived::of(cfg);
    if !within(d.density_ratio, 0.0, MAX_DENSITY_RATIO) {
        return err(
            "arena.h",
            format!(
                "the air at the arena's bottom is {} times rho0 (atmosphere.t0, \
                 atmosphere.lapse_rate, atmosphere.exponent); at most {} is allowed",
                num(d.density_ratio),
                num(MAX_DENSITY_RATIO)
            ),
        );
    }
    if !within(d.thrust_accel, 0.0, MAX_THRUST_ACCEL) {
        return err(
            "uav.max_thrust_sea_level",
            format!(
                "thrust acceleration 2 Fmax / uav.mass is {} m/s^2; at most {} is allowed",
                num(d.thrust_accel),
                num(MAX_THRUST_ACCEL)
            ),
        );
    }
    if !within(d.angular_accel, 0.0, MAX_ANGULAR_ACCEL) {
        return err(
            "uav.inertia",
            format!(
                "angular acceleration uav.arm * Fmax / uav.inertia is {} rad/s^2; at most {} \
                 is allowed",
                num(d.angular_accel),
                num(MAX_ANGULAR_ACCEL)
            ),
        );
    }
    if !within(d.drag_stiffness, 0.0, MAX_DRAG_STIFFNESS) {
        return err(
            "uav.drag_area",
            format!(
                "drag too stiff for the integrator: 2 h k v = {} exceeds {} (h = \
                 control_period / substeps, k from uav.drag_area, atmosphere.rho0 and uav.mass, \
                 v the faster of spawn.speed.max and the terminal speed); lower the drag or \
                 raise substeps",
                num(d.drag_stiffness),
                num(MAX_DRAG_STIFFNESS)
            ),
        );
    }
    if !within(d.episode_steps, 0.0, MAX_EPISODE_STEPS) {
        return err(
            "time_limit.cap",
            format!(
                "time_limit.cap / control_period = {} steps; at most {} are allowed",
                num(d.episode_steps),
                num(MAX_EPISODE_STEPS)
            ),
        );
    }
    Ok(())
}

/// Start A and target D are drawn from the spawn box at least 2 L_stop apart.
/// Some corner of the box lies at least half its diagonal from any A, so
/// with 2 L_stop below that a target always exists, and a uniform draw
/// succeeds with probability about 1/4 or better.
fn check_spawn_geometry(cfg: &SimConfig) -> Result<(), ConfigError> {
    let s = &cfg.spawn;
    let half_diag = 0.5 * s.x.width().hypot(s.h.width());
    // The relative margin absorbs rounding in the fallback's distance.
    // Both sides are finite here (the bounds passed).
    if 2.0 * cfg.l_stop >= half_diag * (1.0 - 1e-9) {
        return err(
            "l_stop",
            format!(
                "start and target must be drawn more than 2 l_stop = {} m apart, but half \
                 the diagonal of the spawn box spawn.x x spawn.h is only {} m; lower l_stop \
                 or widen spawn.x or spawn.h",
                num(2.0 * cfg.l_stop),
                num(half_diag)
            ),
        );
    }
    Ok(())
}

/// The scripted interceptor spawns at least `evade.min_spawn_distance` from
/// A, the interceptor UAV at least 2 `intercept_radius` from A; when random
/// draws miss the arena the fallback steps that far from the spawn centre
/// towards the arena's middle, which stays inside when the step is at most
/// half the arena's smaller extent.
fn check_opponent_spawn(cfg: &SimConfig) -> Result<(), ConfigError> {
    let half_extent = 0.5 * cfg.arena.x.width().min(cfg.arena.h.width());
    let e = &cfg.evade;
    if e.min_spawn_distance <= cfg.intercept_radius {
        return err("evade.min_spawn_distance", "must exceed intercept_radius");
    }
    if e.min_spawn_distance > half_extent {
        return err(
            "evade.min_spawn_distance",
            format!(
                "must be at most half the arena's smaller extent (arena.x, arena.h: {} m), got {}",
                num(half_extent),
                num(e.min_spawn_distance)
            ),
        );
    }
    if 2.0 * cfg.intercept_radius > half_extent {
        return err(
            "intercept_radius",
            format!(
                "twice it (the interceptor UAV's least spawn distance) must be at most half \
                 the arena's smaller extent (arena.x, arena.h: {} m), got 2 x {}",
                num(half_extent),
                num(cfg.intercept_radius)
            ),
        );
    }
    Ok(())
}

impl SimConfig {
    /// Checks every field against [`BOUNDS`], the quantities of [`Derived`]
    /// and the spawn geometry; the error names the first bad setting by its
    /// dotted path (and the others involved in its reason).
    pub fn validate(&self) -> Result<(), ConfigError> {
        check_bounds(self)?;
        let a = &self.atmosphere;
        let arena = &self.arena;
        if arena.x.min >= arena.x.max {
            return err("arena.x", "must have min < max");
        }
        if arena.h.min >= arena.h.max {
            return err("arena.h", "must have min < max");
        }
        // The ISA formula stays real-valued only below T0 / L.
        if a.lapse_rate > 0.0 && arena.h.max + 1000.0 >= a.t0 / a.lapse_rate {
            return err(
                "arena.h",
                "top must stay well below T0 / L (the ISA formula's validity)",
            );
        }
        let s = &self.spawn;
        if s.x.min < arena.x.min || s.x.max > arena.x.max {
            return err("spawn.x", "must lie inside arena.x");
        }
        if s.h.min < arena.h.min || s.h.max > arena.h.max {
            return err("spawn.h", "must lie inside arena.h");
        }
        if s.omega.min.abs().max(s.omega.max.abs()) >= self.omega_limit {
            return err("spawn.omega", "must stay below omega_limit");
        }
        check_derived(self)?;
        if self.dt_min.bound == AccelBound::Thrust {
            let u = &self.uav;
            let top =
                2.0 * u.max_thrust_sea_level * atmosphere::thrust_ratio(a, arena.h.max) / u.mass;
            if top <= a.gravity {
                return err(
                    "dt_min.bound",
                    "thrust bound needs 2 Fmax(H) / m > g over the whole arena",
                );
            }
        }
        let t = &self.time_limit;
        if t.factor == 0.0 && t.margin == 0.0 {
            return err("time_limit", "factor and margin cannot both be 0");
        }
        let i = &self.intercept;
        if i.arrival_penalty != 0.0 && !i.objective.has_arrival_penalty() {
            return err(
                "intercept.arrival_penalty",
                "applies to the defend and guard objectives only; the paper's pursue has none",
            );
        }
        check_spawn_geometry(self)?;
        check_opponent_spawn(self)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn leaves(v: &Value, prefix: &str, out: &mut Vec<String>) {
        match v {
            Value::Object(m) => {
                for (k, x) in m {
                    let p = if prefix.is_empty() {
                        k.clone()
                    } else {
                        format!("{prefix}.{k}")
                    };
                    leaves(x, &p, out);
                }
            }
            Value::Number(_) => out.push(prefix.to_string()),
            _ => {}
        }
    }

    #[test]
    fn every_numeric_setting_has_a_bound_and_every_bound_a_setting() {
        let tree = serde_json::to_value(SimConfig::default()).unwrap();
        let mut paths = Vec::new();
        leaves(&tree, "", &mut paths);
        for p in &paths {
            let own = bound(p).is_some();
            let range = p
                .rsplit_once('.')
                .is_some_and(|(head, end)| matches!(end, "min" | "max") && bound(head).is_some());
            assert!(own || range, "{p} has no bound");
        }
        for b in BOUNDS {
            assert!(lookup(&tree, b.path).is_some(), "{} is no setting", b.path);
            assert!(b.min <= b.max, "{}", b.path);
        }
    }
}
