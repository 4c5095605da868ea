//! The batch's two loops over its worlds, generic over the world model: a
//! reset of the selected worlds and one step of all of them (on rayon's
//! pool when the batch is large), each writing the batch's buffers.

#[cfg(feature = "parallel")]
use super::kernel::{step_parallel, PAR_CHUNK};
use super::kernel::{step_run, Out, StepCtx};
use super::model::Model;
use super::{BatchOptions, RoleBuffers};
use crate::observation::{apply_scaling, ObservationSpec};
use crate::types::{ObservationScaling, Outcome, Role};

/// What a reset writes, borrowed from the batch beside its engine.
pub(super) struct ResetOut<'a> {
    pub(super) opts: &'a BatchOptions,
    pub(super) scale: Option<&'a [f64]>,
    pub(super) roles: &'a [Role],
    pub(super) obs_size: usize,
    pub(super) buf: &'a mut [RoleBuffers; 2],
    pub(super) flags: Flags<'a>,
}

/// Resets the worlds in `mask` (all when `None`); see [`Batch::reset`].
pub(super) fn reset_worlds<M: Model>(
    ctx: &M::Context,
    worlds: &mut [M],
    mask: Option<&[bool]>,
    seed: Option<u64>,
    out: ResetOut<'_>,
) {
    let k = out.obs_size;
    let f = out.flags;
    for (i, w) in worlds.iter_mut().enumerate() {
        let selected = mask.is_none_or(|m| m[i]);
        f.reset[i] = selected;
        if !selected {
            continue;
        }
        let (s, ep) = match seed {
            Some(s) => (s, 0),
            None if w.ever_reset() => (w.seed(), w.episode() + 1),
            None => (out.opts.seed, 0),
        };
        w.reset(ctx, s, out.opts.first_world_index + i as u64, ep);
        f.terminated[i] = false;
        f.truncated[i] = false;
        f.outcome[i] = Outcome::Running;
        f.steps[i] = 0;
        let dt = w.current_dt_min(ctx);
        for &role in out.roles {
            let b = &mut out.buf[role.index()];
            let row = &mut b.obs[i * k..(i + 1) * k];
            w.observe_role(ctx, role, row);
            if let Some(sc) = out.scale {
                apply_scaling(row, sc);
            }
            b.dt_min[i] = dt[role.index()];
            b.reward[i] = 0.0;
        }
    }
}

/// The per-world flag arrays a step writes.
pub(super) struct Flags<'a> {
    pub(super) terminated: &'a mut [bool],
    pub(super) truncated: &'a mut [bool],
    pub(super) outcome: &'a mut [Outcome],
    pub(super) reset: &'a mut [bool],
    pub(super) steps: &'a mut [u32],
}

/// What a step shares between the models: the options, the spec, the roles
/// and which an agent flies, the role buffers and the flags.
pub(super) type Shared<'a> = (
    &'a BatchOptions,
    &'a ObservationSpec,
    &'static [Role],
    [bool; 2],
    &'a mut [RoleBuffers; 2],
    Flags<'a>,
);

/// One step of every world of one model, on rayon's pool when large.
pub(super) fn run<M: Model>(
    ctx: &M::Context,
    pilot: &M::Pilot,
    worlds: &mut [M],
    shared: Shared<'_>,
) {
    let (opts, spec, roles, agent, buf, flags) = shared;
    let sc = StepCtx::<M> {
        ctx,
        roles,
        agent,
        autoreset: opts.autoreset,
        scale: (opts.scaling == ObservationScaling::Normalized).then_some(&spec.scale[..]),
        pilot,
        repeat: opts.action_repeat,
    };
    let [b0, b1] = buf;
    let out = Out {
        obs: [&mut b0.obs, &mut b1.obs],
        reward: [&mut b0.reward, &mut b1.reward],
        dt_min: [&mut b0.dt_min, &mut b1.dt_min],
        final_obs: [&mut b0.final_obs, &mut b1.final_obs],
        final_dt_min: [&mut b0.final_dt_min, &mut b1.final_dt_min],
        actions: [&b0.actions, &b1.actions],
        terminated: flags.terminated,
        truncated: flags.truncated,
        outcome: flags.outcome,
        reset: flags.reset,
        steps: flags.steps,
    };
    let base = opts.first_world_index;
    #[cfg(feature = "parallel")]
    {
        if opts.parallel && worlds.len() >= 2 * PAR_CHUNK && rayon::current_num_threads() > 1 {
            step_parallel(&sc, worlds, base, out);
            return;
        }
    }
    step_run(&sc, worlds, base, out);
}
