//! Every setting of the world, with its defaults and bounds (`docs/settings.md`).
//!
//! The whole tree is serde-(de)serialisable; [`SimConfig::validate`] (in
//! [`crate::validate`], with every setting's bounds) names the first bad field
//! by its dotted path, and [`SimConfig::with_overrides`] (in
//! [`crate::overrides`]) applies `path = value` overrides (what the server's
//! `settings` map carries). This module depends on neither.

use serde::{Deserialize, Serialize};

use crate::error::ConfigError;
pub use crate::intercept::{InterceptParams, InterceptorObjective};

/// A closed interval `[min, max]` a value is drawn from uniformly.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Range {
    /// Lower end.
    pub min: f64,
    /// Upper end (at least `min`).
    pub max: f64,
}

impl Range {
    /// The interval `[min, max]`.
    pub const fn new(min: f64, max: f64) -> Self {
        Self { min, max }
    }

    /// Width `max - min`.
    pub fn width(&self) -> f64 {
        self.max - self.min
    }

    /// Finite ends, `min <= max` and a finite width: a uniform draw needs
    /// all three (rand refuses a range whose width overflows to infinity).
    pub(crate) fn validate(&self, path: &str) -> Result<(), ConfigError> {
        if !self.min.is_finite() || !self.max.is_finite() {
            return Err(ConfigError::new(path, "bounds must be finite"));
        }
        if self.min > self.max {
            return Err(ConfigError::new(path, "min must not exceed max"));
        }
        if !self.width().is_finite() {
            return Err(ConfigError::new(
                path,
                format!("width max - min must be finite, got {}", self.width()),
            ));
        }
        Ok(())
    }
}

/// Physical parameters of one UAV (the paper's section 4).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct UavParams {
    /// Mass m, kg.
    pub mass: f64,
    /// Moment of inertia Iz, kg m^2.
    pub inertia: f64,
    /// Drag coefficient times area, CxS, m^2.
    pub drag_area: f64,
    /// Arm h of the rotor forces about the centre of mass, m.
    pub arm: f64,
    /// Maximum thrust of ONE rotor at sea level, Fmax(0), N.
    pub max_thrust_sea_level: f64,
}

impl Default for UavParams {
    fn default() -> Self {
        Self {
            mass: 5.0,
            inertia: 1.25,
            drag_area: 0.2,
            arm: 0.5,
            max_thrust_sea_level: 42.0,
        }
    }
}

/// The ISA troposphere (0 to 11 km).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct AtmosphereParams {
    /// Sea-level density rho0, kg/m^3.
    pub rho0: f64,
    /// Sea-level temperature T0, K.
    pub t0: f64,
    /// Temperature lapse rate L, K/m.
    pub lapse_rate: f64,
    /// Density exponent k = g0 M0 / (R L) - 1.
    pub exponent: f64,
    /// Gravitational acceleration g, m/s^2.
    pub gravity: f64,
}

impl Default for AtmosphereParams {
    fn default() -> Self {
        Self {
            rho0: 1.225,
            t0: 288.15,
            lapse_rate: 0.0065,
            exponent: 4.255876,
            gravity: 9.80665,
        }
    }
}

/// The rectangle the UAVs must stay in.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Arena {
    /// Horizontal extent, m.
    pub x: Range,
    /// Height extent, m.
    pub h: Range,
}

impl Default for Arena {
    fn default() -> Self {
        Self {
            x: Range::new(-5000.0, 5000.0),
            h: Range::new(0.0, 3000.0),
        }
    }
}

/// Which acceleration bound `dt_min` uses.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum AccelBound {
    /// |a(tau)| <= a_max (the paper's default).
    #[default]
    Acceleration,
    /// |a(tau) + g e_up| <= 2 Fmax(H) / m: the curve must be flyable with
    /// the thrust available at the current height.
    Thrust,
}

/// Settings of the Bezier time estimate.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct DtMinParams {
    /// Speed bound v_max, m/s.
    pub v_max: f64,
    /// Acceleration bound a_max, m/s^2 (used by [`AccelBound::Acceleration`]).
    pub a_max: f64,
    /// Which acceleration bound applies.
    pub bound: AccelBound,
}

impl Default for DtMinParams {
    fn default() -> Self {
        Self {
            v_max: 35.0,
            a_max: 16.8,
            bound: AccelBound::Acceleration,
        }
    }
}

/// The terminal bonus paid on reaching the target.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum TerminalBonusKind {
    /// The paper's `scale * (2 L_stop / |v_D + v_n|) / dt_min_n`, guarded:
    /// the denominator speed is floored at `speed_floor` and the ratio capped
    /// at `ratio_cap`.
    #[default]
    Paper,
    /// `scale * exp(-|v_D - v_n| / speed_scale)`: falls smoothly with the
    /// velocity error, so it cannot be gamed by arriving against v_D.
    VelocityMatch,
    /// No bonus.
    None,
}

/// Settings of the terminal bonus.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct TerminalBonus {
    /// Which formula.
    pub kind: TerminalBonusKind,
    /// Points at a ratio of 1 (paper) or a perfect match (velocity_match).
    pub scale: f64,
    /// Paper: floor of |v_D + v_n|, m/s.
    pub speed_floor: f64,
    /// Paper: floor of dt_min_n, s.
    pub dt_min_floor: f64,
    /// Paper: cap of the ratio (2 L_stop / |v_D + v_n|) / dt_min_n.
    pub ratio_cap: f64,
    /// velocity_match: the velocity error that divides the bonus by e, m/s.
    pub speed_scale: f64,
}

impl Default for TerminalBonus {
    fn default() -> Self {
        Self {
            kind: TerminalBonusKind::Paper,
            scale: 100.0,
            speed_floor: 1.0,
            dt_min_floor: 0.05,
            ratio_cap: 3.0,
            speed_scale: 5.0,
        }
    }
}

/// When an episode is truncated: `min(cap, factor * dt_min(s0) + margin)`
/// seconds of simulated time.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct TimeLimit {
    /// Multiple of the initial dt_min.
    pub factor: f64,
    /// Seconds added to it.
    pub margin: f64,
    /// Absolute cap, s.
    pub cap: f64,
}

impl Default for TimeLimit {
    fn default() -> Self {
        Self {
            factor: 2.0,
            margin: 30.0,
            cap: 1200.0,
        }
    }
}

/// Where and how the evader and its target start (scenario 1, reused by 2 and 3).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Spawn {
    /// Start and target x, m.
    pub x: Range,
    /// Start and target height, m.
    pub h: Range,
    /// Initial speed, m/s (direction uniform in [-pi, pi]).
    pub speed: Range,
    /// Initial inclination beta, degrees.
    pub beta_deg: Range,
    /// Initial angular velocity, rad/s.
    pub omega: Range,
    /// Required speed at the target |v_D|, m/s (direction uniform).
    pub target_speed: Range,
}

impl Default for Spawn {
    fn default() -> Self {
        Self {
            x: Range::new(-4000.0, 4000.0),
            h: Range::new(0.0, 2500.0),
            speed: Range::new(0.0, 2.0),
            beta_deg: Range::new(-10.0, 10.0),
            omega: Range::new(-0.01, 0.01),
            target_speed: Range::new(1.0, 13.0),
        }
    }
}

/// Guidance law of the scripted interceptor.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum Guidance {
    /// The paper's lead pursuit: turn at full rate towards A + mu v when it
    /// is outside the dead zone.
    #[default]
    LeadPursuit,
    /// Proportional navigation: turn rate = gain * line-of-sight rate,
    /// limited to a_M / |v_M|; with the UAV more than 90 degrees off the
    /// nose it first turns towards it at full rate.
    ProportionalNavigation,
}

/// The scripted interceptor of scenario 2.
///
/// The default ranges make it more manoeuvrable than the UAV, as the paper
/// asks, without making it faster: its lateral acceleration (20-30 m/s^2)
/// exceeds the UAV's whole thrust acceleration 2 Fmax / m = 16.8 m/s^2, and at
/// 15-20 m/s it turns at 1-2 rad/s on a radius of 7.5-20 m. The UAV at its
/// 25 m/s cruise turns at 0.28-1.06 rad/s: its normal acceleration is the
/// thrust's 16.8 m/s^2 with gravity's 9.81 added or taken away, so the rate
/// depends on its heading and on which way it turns (0.28 pulling up out of
/// level flight, 1.06 pushing over into a dive).
/// Spawning within 0.9 dt_min(s0) |v_M| of the UAV, it can reach the UAV's
/// path before the UAV reaches its target: it catches the baseline pilot in
/// 28% of episodes (`sim/examples/evade_feasibility.rs`).
/// The earlier default, 36-45 m/s, was faster than the UAV can fly and
/// caught the pilot in 93%; no hand-written evader did better, so the task
/// could hardly be learned. It stays available through the settings.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct EvadeParams {
    /// Constant speed |v_M|, m/s.
    pub speed: Range,
    /// Lateral acceleration limit a_M, m/s^2.
    pub lateral_accel: Range,
    /// Lead coefficient lambda (0 pure pursuit, 1 full lead).
    pub lead: Range,
    /// Dead-zone angle eps_M, degrees: no turn while the lead point is within eps_M/2.
    pub dead_zone_deg: Range,
    /// Spawn radius as a multiple of dt_min(s0) |v_M| (the paper's 0.9).
    pub spawn_factor: f64,
    /// Least spawn distance from the UAV, m (so no episode starts intercepted).
    pub min_spawn_distance: f64,
    /// Guidance law.
    pub guidance: Guidance,
    /// Proportional-navigation gain N.
    pub pn_gain: f64,
}

impl Default for EvadeParams {
    fn default() -> Self {
        Self {
            speed: Range::new(15.0, 20.0),
            lateral_accel: Range::new(20.0, 30.0),
            lead: Range::new(0.0, 1.0),
            dead_zone_deg: Range::new(1.0, 4.0),
            spawn_factor: 0.9,
            min_spawn_distance: 200.0,
            guidance: Guidance::LeadPursuit,
            pn_gain: 3.0,
        }
    }
}

/// Every setting of the world.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct SimConfig {
    /// UAV parameters (both UAVs of scenario 3 share them).
    pub uav: UavParams,
    /// Atmosphere.
    pub atmosphere: AtmosphereParams,
    /// Control period t_s, s.
    pub control_period: f64,
    /// RK4 sub-steps per control period. The default 2 (h = 0.025 s) stays
    /// within 1 micrometre of a 32-sub-step reference over a 75 s piloted
    /// flight (`tests/integrator_order.rs`); raise it for violent spins.
    pub substeps: u32,
    /// Arena bounds.
    pub arena: Arena,
    /// |omega| above this ends the episode, rad/s.
    pub omega_limit: f64,
    /// Success radius L_stop around the target, m.
    pub l_stop: f64,
    /// Interception radius, m.
    pub intercept_radius: f64,
    /// Penalty for leaving the arena, spinning or being intercepted (and the
    /// interceptor's reward for an interception).
    pub penalty: f64,
    /// Bezier time estimate.
    pub dt_min: DtMinParams,
    /// Terminal bonus.
    pub terminal_bonus: TerminalBonus,
    /// Truncation.
    pub time_limit: TimeLimit,
    /// Start states.
    pub spawn: Spawn,
    /// Scenario 2.
    pub evade: EvadeParams,
    /// Scenario 3.
    pub intercept: InterceptParams,
}

impl Default for SimConfig {
    fn default() -> Self {
        Self {
            uav: UavParams::default(),
            atmosphere: AtmosphereParams::default(),
            control_period: 0.05,
            substeps: 2,
            arena: Arena::default(),
            omega_limit: 20.0,
            l_stop: 10.0,
            intercept_radius: 10.0,
            penalty: 100.0,
            dt_min: DtMinParams::default(),
            terminal_bonus: TerminalBonus::default(),
            time_limit: TimeLimit::default(),
            spawn: Spawn::default(),
            evade: EvadeParams::default(),
            intercept: InterceptParams::default(),
        }
    }
}

impl SimConfig {
    /// The configuration as pretty JSON.
    pub fn to_json(&self) -> String {
        serde_json::to_string_pretty(self).expect("SimConfig always serialises")
    }
}
