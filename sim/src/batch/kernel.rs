//! The step kernel of [`Batch`](super::Batch): one contiguous run of worlds
//! stepped into borrowed output slices, split in halves across rayon's pool
//! for large batches. Each world writes only its own rows, so the result is
//! the same whatever the split or the thread count.

use super::model::{Model, MAX_ACTIONS, MAX_OBS};
use crate::observation::apply_scaling;
use crate::types::{AutoresetMode, Outcome, Role};
use crate::world::StepReport;
use crate::world::LANES;

/// Worlds per parallel work item; below two of these a batch steps on the calling thread.
#[cfg(feature = "parallel")]
pub(super) const PAR_CHUNK: usize = 128;

/// Borrowed output slices of a contiguous run of worlds.
pub(super) struct Out<'a> {
    pub(super) obs: [&'a mut [f64]; 2],
    pub(super) reward: [&'a mut [f64]; 2],
    pub(super) dt_min: [&'a mut [f64]; 2],
    pub(super) final_obs: [&'a mut [f64]; 2],
    pub(super) final_dt_min: [&'a mut [f64]; 2],
    pub(super) actions: [&'a [f64]; 2],
    pub(super) terminated: &'a mut [bool],
    pub(super) truncated: &'a mut [bool],
    pub(super) outcome: &'a mut [Outcome],
    pub(super) reset: &'a mut [bool],
    pub(super) steps: &'a mut [u32],
}

#[cfg(feature = "parallel")]
fn split_mut<T>(s: &mut [T], at: usize) -> (&mut [T], &mut [T]) {
    if s.is_empty() {
        (&mut [], &mut [])
    } else {
        s.split_at_mut(at)
    }
}

#[cfg(feature = "parallel")]
fn split_ref<T>(s: &[T], at: usize) -> (&[T], &[T]) {
    if s.is_empty() {
        (&[], &[])
    } else {
        s.split_at(at)
    }
}

impl<'a> Out<'a> {
    /// Splits after `k` worlds of `obs_size` observations and
    /// `action_size` actions each.
    #[cfg(feature = "parallel")]
    fn split(self, k: usize, obs_size: usize, action_size: usize) -> (Out<'a>, Out<'a>) {
        let [o0, o1] = self.obs;
        let [r0, r1] = self.reward;
        let [d0, d1] = self.dt_min;
        let [f0, f1] = self.final_obs;
        let [g0, g1] = self.final_dt_min;
        let [a0, a1] = self.actions;
        let (o0a, o0b) = split_mut(o0, k * obs_size);
        let (o1a, o1b) = split_mut(o1, k * obs_size);
        let (r0a, r0b) = split_mut(r0, k);
        let (r1a, r1b) = split_mut(r1, k);
        let (d0a, d0b) = split_mut(d0, k);
        let (d1a, d1b) = split_mut(d1, k);
        let (f0a, f0b) = split_mut(f0, k * obs_size);
        let (f1a, f1b) = split_mut(f1, k * obs_size);
        let (g0a, g0b) = split_mut(g0, k);
        let (g1a, g1b) = split_mut(g1, k);
        let (a0a, a0b) = split_ref(a0, k * action_size);
        let (a1a, a1b) = split_ref(a1, k * action_size);
        let (ta, tb) = split_mut(self.terminated, k);
        let (ua, ub) = split_mut(self.truncated, k);
        let (ca, cb) = split_mut(self.outcome, k);
        let (ea, eb) = split_mut(self.reset, k);
        let (sa, sb) = split_mut(self.steps, k);
        (
            Out {
                obs: [o0a, o1a],
                reward: [r0a, r1a],
                dt_min: [d0a, d1a],
                final_obs: [f0a, f1a],
                final_dt_min: [g0a, g1a],
                actions: [a0a, a1a],
                terminated: ta,
                truncated: ua,
                outcome: ca,
                reset: ea,
                steps: sa,
            },
            Out {
                obs: [o0b, o1b],
                reward: [r0b, r1b],
                dt_min: [d0b, d1b],
                final_obs: [f0b, f1b],
                final_dt_min: [g0b, g1b],
                actions: [a0b, a1b],
                terminated: tb,
                truncated: ub,
                outcome: cb,
                reset: eb,
                steps: sb,
            },
        )
    }
}

/// Shared, read-only inputs of a step.
pub(super) struct StepCtx<'a, M: Model> {
    pub(super) ctx: &'a M::Context,
    pub(super) roles: &'static [Role],
    pub(super) agent: [bool; 2],
    pub(super) autoreset: AutoresetMode,
    pub(super) scale: Option<&'a [f64]>,
    pub(super) pilot: &'a M::Pilot,
    /// Control periods per step (`BatchOptions::action_repeat`, at least 1).
    pub(super) repeat: u32,
}

#[cfg(feature = "parallel")]
pub(super) fn step_parallel<M: Model>(
    sc: &StepCtx<'_, M>,
    worlds: &mut [M],
    first: u64,
    out: Out<'_>,
) {
    if worlds.len() <= PAR_CHUNK {
        step_run(sc, worlds, first, out);
        return;
    }
    let k = worlds.len() / 2;
    let (wa, wb) = worlds.split_at_mut(k);
    let (oa, ob) = out.split(k, M::OBS_SIZE, M::ACTION_SIZE);
    rayon::join(
        || step_parallel(sc, wa, first, oa),
        || step_parallel(sc, wb, first + k as u64, ob),
    );
}

/// Steps a contiguous run of worlds whose first global index is `first`,
/// [`LANES`] worlds at a time so that the model can integrate them side by
/// side ([`Model::step_lanes`]).
pub(super) fn step_run<M: Model>(
    sc: &StepCtx<'_, M>,
    worlds: &mut [M],
    first: u64,
    mut out: Out<'_>,
) {
    let ctx = sc.ctx;
    const { assert!(M::OBS_SIZE <= MAX_OBS && M::ACTION_SIZE <= MAX_ACTIONS) };
    for (c, chunk) in worlds.chunks_mut(LANES).enumerate() {
        let j0 = c * LANES;
        let mut stepping = [false; LANES];
        for (l, w) in chunk.iter_mut().enumerate() {
            let j = j0 + l;
            if w.is_done() && sc.autoreset == AutoresetMode::NextStep {
                // The step after an ended episode starts the next one instead.
                let ep = w.episode() + 1;
                let seed = w.seed();
                w.reset(ctx, seed, first + j as u64, ep);
                write_reset(sc, w, j, &mut out);
                out.reset[j] = true;
            } else {
                stepping[l] = true;
            }
        }
        let reports = step_held(sc, chunk, j0, &out.actions, stepping);
        for (l, w) in chunk.iter_mut().enumerate() {
            if stepping[l] {
                let j = j0 + l;
                write_step(sc, w, first + j as u64, j, &reports[l], &mut out);
            }
        }
    }
}

/// Writes world `w`'s (row `j`, global index `index`) outputs after its step
/// `rep`, and starts its next episode at once under same-step autoreset.
fn write_step<M: Model>(
    sc: &StepCtx<'_, M>,
    w: &mut M,
    index: u64,
    j: usize,
    rep: &StepReport,
    out: &mut Out<'_>,
) {
    let ctx = sc.ctx;
    let obs_size = M::OBS_SIZE;
    out.terminated[j] = rep.outcome.is_terminal();
    out.truncated[j] = rep.outcome == Outcome::TimeLimit;
    out.outcome[j] = rep.outcome;
    out.steps[j] = w.steps();
    out.reset[j] = false;
    for &role in sc.roles {
        let r = role.index();
        out.reward[r][j] = rep.reward[r];
        out.dt_min[r][j] = rep.dt_min[r];
        let row = &mut out.obs[r][j * obs_size..(j + 1) * obs_size];
        w.observe_role(ctx, role, row);
        if let Some(s) = sc.scale {
            apply_scaling(row, s);
        }
    }
    if rep.outcome.is_done() && sc.autoreset == AutoresetMode::SameStep {
        for &role in sc.roles {
            let r = role.index();
            let (src, dst) = (&out.obs[r][j * obs_size..(j + 1) * obs_size], j * obs_size);
            let mut tmp = [0.0; MAX_OBS];
            tmp[..obs_size].copy_from_slice(src);
            out.final_obs[r][dst..dst + obs_size].copy_from_slice(&tmp[..obs_size]);
            out.final_dt_min[r][j] = rep.dt_min[r];
        }
        let ep = w.episode() + 1;
        let seed = w.seed();
        w.reset(ctx, seed, index, ep);
        // Keep the finished episode's reward and flags; report the fresh start.
        for &role in sc.roles {
            let r = role.index();
            let row = &mut out.obs[r][j * obs_size..(j + 1) * obs_size];
            w.observe_role(ctx, role, row);
            if let Some(s) = sc.scale {
                apply_scaling(row, s);
            }
            out.dt_min[r][j] = w.current_dt_min(ctx)[r];
        }
        out.steps[j] = 0;
        out.reset[j] = true;
    } else if sc.autoreset == AutoresetMode::SameStep {
        for &role in sc.roles {
            let r = role.index();
            out.final_obs[r][j * obs_size..(j + 1) * obs_size].fill(0.0);
            out.final_dt_min[r][j] = 0.0;
        }
    }
}

/// Flies the `stepping` worlds of `chunk` (rows from `j0`) for up to
/// `sc.repeat` control periods with their agents' actions held, each
/// stopping where its episode ends; the pilot-flown roles decide every
/// period. Rewards add up over the periods flown.
fn step_held<M: Model>(
    sc: &StepCtx<'_, M>,
    chunk: &mut [M],
    j0: usize,
    actions: &[&[f64]; 2],
    stepping: [bool; LANES],
) -> [StepReport; LANES] {
    let k = M::ACTION_SIZE;
    let mut raw = [0.0; MAX_OBS];
    let mut total = [[0.0; 2]; LANES];
    let mut reports = [StepReport::default(); LANES];
    let mut going = stepping;
    let mut period = 0;
    loop {
        let mut acts = [[[0.0; MAX_ACTIONS]; 2]; LANES];
        for (l, w) in chunk.iter().enumerate() {
            if !going[l] {
                continue;
            }
            let j = j0 + l;
            for &role in sc.roles {
                let r = role.index();
                if sc.agent[r] {
                    acts[l][r][..k].copy_from_slice(&actions[r][j * k..(j + 1) * k]);
                } else {
                    w.observe_role(sc.ctx, role, &mut raw[..M::OBS_SIZE]);
                    acts[l][r] = M::pilot_act(sc.pilot, role, &raw[..M::OBS_SIZE]);
                }
            }
        }
        let reps = M::step_lanes(sc.ctx, chunk, &acts, going);
        period += 1;
        for l in 0..LANES {
            if !going[l] {
                continue;
            }
            let mut rep = reps[l];
            if sc.repeat == 1 {
                reports[l] = rep;
                going[l] = false;
                continue;
            }
            total[l][0] += rep.reward[0];
            total[l][1] += rep.reward[1];
            if rep.outcome.is_done() || period >= sc.repeat {
                rep.reward = total[l];
                reports[l] = rep;
                going[l] = false;
            }
        }
        if !going.iter().any(|&g| g) {
            return reports;
        }
    }
}

/// Writes a freshly reset world's outputs (reward 0, flags clear).
fn write_reset<M: Model>(sc: &StepCtx<'_, M>, w: &M, j: usize, out: &mut Out<'_>) {
    let obs_size = M::OBS_SIZE;
    out.terminated[j] = false;
    out.truncated[j] = false;
    out.outcome[j] = Outcome::Running;
    out.steps[j] = 0;
    for &role in sc.roles {
        let r = role.index();
        out.reward[r][j] = 0.0;
        out.dt_min[r][j] = w.current_dt_min(sc.ctx)[r];
        let row = &mut out.obs[r][j * obs_size..(j + 1) * obs_size];
        w.observe_role(sc.ctx, role, row);
        if let Some(s) = sc.scale {
            apply_scaling(row, s);
        }
        if sc.autoreset == AutoresetMode::SameStep {
            out.final_obs[r][j * obs_size..(j + 1) * obs_size].fill(0.0);
            out.final_dt_min[r][j] = 0.0;
        }
    }
}
