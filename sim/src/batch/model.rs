//! What the batch kernel needs of a world type, so that one kernel steps
//! the 2-D [`World`] and the 3-D [`World3`] alike.

use crate::pilot::Pilot;
use crate::types::Role;
use crate::world::{StepReport, World, WorldContext, LANES};
use crate::world3d::{Pilot3, World3, World3Context};

/// Largest observation row of any model (the kernel's scratch size).
pub const MAX_OBS: usize = 32;
/// Largest action row of any model.
pub const MAX_ACTIONS: usize = 4;

/// A world the batch can step: its context, pilot and array sizes, and the
/// episode operations the kernel calls.
pub trait Model: Clone + Default + Send + Sync {
    /// Constants shared by all worlds of a batch.
    type Context: Sync;
    /// The baseline pilot flying the roles no agent holds.
    type Pilot: Sync;
    /// Observations per role and world (at most [`MAX_OBS`]).
    const OBS_SIZE: usize;
    /// Actions per role and world (at most [`MAX_ACTIONS`]).
    const ACTION_SIZE: usize;

    /// Seed of the current episode series.
    fn seed(&self) -> u64;
    /// Index of the current episode in its series.
    fn episode(&self) -> u64;
    /// True once reset at least once.
    fn ever_reset(&self) -> bool;
    /// True when the current episode has ended.
    fn is_done(&self) -> bool;
    /// Steps taken in the current episode.
    fn steps(&self) -> u32;
    /// dt_min per role in the current state.
    fn current_dt_min(&self, ctx: &Self::Context) -> [f64; 2];
    /// Starts episode `episode` of series `seed` for world `index`.
    fn reset(&mut self, ctx: &Self::Context, seed: u64, index: u64, episode: u64);
    /// Writes `role`'s raw observation row.
    fn observe_role(&self, ctx: &Self::Context, role: Role, out: &mut [f64]);
    /// One control period with each role's action row (first `ACTION_SIZE` values).
    fn step(&mut self, ctx: &Self::Context, actions: &[[f64; MAX_ACTIONS]; 2]) -> StepReport;
    /// The pilot's action row for `role` from its raw observation row.
    fn pilot_act(pilot: &Self::Pilot, role: Role, obs: &[f64]) -> [f64; MAX_ACTIONS];
    /// [`Model::step`] for each world of `worlds` (at most [`LANES`]) whose
    /// `stepping` flag is set, with its own actions; a default report for
    /// the others. A model may step them together (the 2-D world integrates
    /// them in lanes); each world's result must be its own `step`'s.
    fn step_lanes(
        ctx: &Self::Context,
        worlds: &mut [Self],
        actions: &[[[f64; MAX_ACTIONS]; 2]; LANES],
        stepping: [bool; LANES],
    ) -> [StepReport; LANES] {
        let mut reports = [StepReport::default(); LANES];
        for (l, w) in worlds.iter_mut().enumerate().take(LANES) {
            if stepping[l] {
                reports[l] = w.step(ctx, &actions[l]);
            }
        }
        reports
    }
}

impl Model for World {
    type Context = WorldContext;
    type Pilot = Pilot;
    const OBS_SIZE: usize = crate::observation::OBS_SIZE;
    const ACTION_SIZE: usize = crate::observation::ACTION_SIZE;

    fn seed(&self) -> u64 {
        World::seed(self)
    }
    fn episode(&self) -> u64 {
        World::episode(self)
    }
    fn ever_reset(&self) -> bool {
        World::ever_reset(self)
    }
    fn is_done(&self) -> bool {
        World::is_done(self)
    }
    fn steps(&self) -> u32 {
        World::steps(self)
    }
    fn current_dt_min(&self, _ctx: &WorldContext) -> [f64; 2] {
        World::current_dt_min(self)
    }
    fn reset(&mut self, ctx: &WorldContext, seed: u64, index: u64, episode: u64) {
        World::reset(self, ctx, seed, index, episode)
    }
    fn observe_role(&self, ctx: &WorldContext, role: Role, out: &mut [f64]) {
        World::observe_role(self, ctx, role, out)
    }
    #[inline]
    fn step(&mut self, ctx: &WorldContext, a: &[[f64; MAX_ACTIONS]; 2]) -> StepReport {
        World::step(self, ctx, [[a[0][0], a[0][1]], [a[1][0], a[1][1]]])
    }
    #[inline]
    fn pilot_act(pilot: &Pilot, role: Role, obs: &[f64]) -> [f64; MAX_ACTIONS] {
        let [a1, a2] = pilot.act_as(role, obs);
        [a1, a2, 0.0, 0.0]
    }
    #[inline]
    fn step_lanes(
        ctx: &WorldContext,
        worlds: &mut [World],
        a: &[[[f64; MAX_ACTIONS]; 2]; LANES],
        stepping: [bool; LANES],
    ) -> [StepReport; LANES] {
        let actions = a.map(|a| [[a[0][0], a[0][1]], [a[1][0], a[1][1]]]);
        World::step_lanes(ctx, worlds, &actions, stepping)
    }
}

impl Model for World3 {
    type Context = World3Context;
    type Pilot = Pilot3;
    const OBS_SIZE: usize = crate::world3d::OBS3_SIZE;
    const ACTION_SIZE: usize = crate::world3d::ACTION3_SIZE;

    fn seed(&self) -> u64 {
        World3::seed(self)
    }
    fn episode(&self) -> u64 {
        World3::episode(self)
    }
    fn ever_reset(&self) -> bool {
        World3::ever_reset(self)
    }
    fn is_done(&self) -> bool {
        World3::is_done(self)
    }
    fn steps(&self) -> u32 {
        World3::steps(self)
    }
    fn current_dt_min(&self, _ctx: &World3Context) -> [f64; 2] {
        World3::current_dt_min_roles(self)
    }
    fn reset(&mut self, ctx: &World3Context, seed: u64, index: u64, episode: u64) {
        World3::reset(self, ctx, seed, index, episode)
    }
    fn observe_role(&self, ctx: &World3Context, role: Role, out: &mut [f64]) {
        World3::observe_role(self, ctx, role, out)
    }
    #[inline]
    fn step(&mut self, ctx: &World3Context, a: &[[f64; MAX_ACTIONS]; 2]) -> StepReport {
        World3::step_roles(self, ctx, a)
    }
    #[inline]
    fn pilot_act(pilot: &Pilot3, role: Role, obs: &[f64]) -> [f64; MAX_ACTIONS] {
        pilot.act_as(role, obs)
    }
}
