//! What a tick of a batch costs before it runs, in work units: worlds x
//! action repeat x UAVs x (substeps x the model's cost per RK4 substep + its
//! cost per control period). The server routes, caps and shares ticks by it.
//!
//! One unit is about one 2-D RK4 substep of one UAV: some 50 ns of one core
//! of the reference machine (`cargo bench -p uavsim-server --bench
//! step_cost` prints the measured ns per unit of each model).

use std::fmt;

use crate::types::Scenario;

/// Units of one RK4 substep of one UAV, by model: 2-D, 3-D.
const SUBSTEP_UNITS: [u64; 2] = [1, 4];
/// Units of one control period of one UAV beyond its substeps (reward,
/// dt_min, observation, pilot), by model: 2-D, 3-D.
const PERIOD_UNITS: [u64; 2] = [4, 6];
/// Units of resetting one world (spawn, first observation), per UAV.
const RESET_UNITS: u64 = 8;

/// The factors of a tick's cost, kept so that a refusal can name them.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct TickCost {
    /// Worlds stepped or reset.
    pub worlds: u64,
    /// Control periods per step (1 for a reset).
    pub action_repeat: u64,
    /// UAVs flown in each world (the scripted interceptor counts).
    pub uavs: u64,
    /// RK4 substeps per control period (0 for a reset).
    pub substeps: u64,
    /// 2 or 3.
    pub dimensions: u32,
}

impl TickCost {
    /// The cost of one step of `worlds` worlds of `scenario`.
    pub fn step(
        scenario: Scenario,
        dimensions: u32,
        worlds: usize,
        substeps: u32,
        action_repeat: u32,
    ) -> Self {
        Self {
            worlds: worlds as u64,
            action_repeat: u64::from(action_repeat.max(1)),
            uavs: uavs(scenario),
            substeps: u64::from(substeps),
            dimensions,
        }
    }

    /// The cost of resetting `worlds` worlds of `scenario`.
    pub fn reset(scenario: Scenario, dimensions: u32, worlds: usize) -> Self {
        Self {
            worlds: worlds as u64,
            action_repeat: 1,
            uavs: uavs(scenario),
            substeps: 0,
            dimensions,
        }
    }

    fn model(&self) -> usize {
        usize::from(self.dimensions >= 3)
    }

    /// Units of one UAV's control period (or reset) in this model.
    pub fn per_uav_period(&self) -> u64 {
        if self.substeps == 0 {
            return RESET_UNITS;
        }
        let m = self.model();
        self.substeps
            .saturating_mul(SUBSTEP_UNITS[m])
            .saturating_add(PERIOD_UNITS[m])
    }

    /// The whole tick's units (saturating: a cap compares against it).
    pub fn units(&self) -> u64 {
        self.worlds
            .saturating_mul(self.action_repeat)
            .saturating_mul(self.uavs)
            .saturating_mul(self.per_uav_period())
    }
}

/// UAVs flown in one world of `scenario`.
fn uavs(scenario: Scenario) -> u64 {
    match scenario {
        Scenario::FlyToPoint => 1,
        Scenario::Evade | Scenario::Intercept => 2,
    }
}

/// The product spelled out, as a refusal names it.
impl fmt::Display for TickCost {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let m = self.model();
        if self.substeps == 0 {
            return write!(
                f,
                "{} worlds x {} UAVs x {RESET_UNITS} per reset = {} work units",
                self.worlds,
                self.uavs,
                self.units()
            );
        }
        write!(
            f,
            "{} worlds x {} action_repeat x {} UAVs x ({} substeps x {} + {}) ({}-D) = {} work units",
            self.worlds,
            self.action_repeat,
            self.uavs,
            self.substeps,
            SUBSTEP_UNITS[m],
            PERIOD_UNITS[m],
            self.dimensions,
            self.units()
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn units_are_the_product_of_the_factors() {
        let fly = TickCost::step(Scenario::FlyToPoint, 2, 1, 2, 1);
        assert_eq!(fly.units(), 2 + 4);
        let bomb = TickCost::step(Scenario::FlyToPoint, 3, 32, 1000, 100);
        assert_eq!(bomb.units(), 32 * 100 * (1000 * 4 + 6));
        let duel = TickCost::step(Scenario::Intercept, 2, 10, 3, 5);
        assert_eq!(duel.units(), 10 * 5 * 2 * (3 + 4));
        assert!(
            TickCost::step(Scenario::Evade, 3, 1, 2, 1).units()
                > TickCost::step(Scenario::Evade, 2, 1, 2, 1).units()
        );
        assert_eq!(TickCost::reset(Scenario::Evade, 2, 3).units(), 3 * 2 * 8);
    }

    #[test]
    fn huge_products_saturate_and_the_text_names_them() {
        let c = TickCost::step(Scenario::Intercept, 3, usize::MAX, 1000, 100);
        assert_eq!(c.units(), u64::MAX);
        let text = TickCost::step(Scenario::FlyToPoint, 3, 32, 1000, 100).to_string();
        assert!(text.contains("32 worlds x 100 action_repeat x 1 UAVs x (1000 substeps x 4 + 6)"));
        assert!(text.ends_with("= 12819200 work units"), "{text}");
    }
}
