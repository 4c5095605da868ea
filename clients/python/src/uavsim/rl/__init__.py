"""Training, evaluation and plots of uavsim policies, by concern.

* :mod:`.options`: the trainer's command line (no torch: ``--help`` stays fast).
* :mod:`.algorithms`: actor and critics (400-300 ReLU, the paper's), :class:`~.algorithms.Learner`
  over torchrl's SAC/TD3/DDPG losses, :class:`~.algorithms.AlgoConfig`.
* :mod:`.buffer`: collector batches into transitions; replay-buffer dumps.
* :mod:`.logs`: the per-episode CSV and the evaluation log.
* :mod:`.checkpoint`: policy and training checkpoints, resuming a run.
* :mod:`.hooks`: :class:`~.hooks.Hook`, the pieces a run composes from, and :class:`~.hooks.Run`.
* :mod:`.periodic_eval`: periodic deterministic evaluations (a hook).
* :mod:`.train`: the training loop.
* :mod:`.evaluate`, :mod:`.plot`: evaluations on fixed seeds, figures and tables.

Nothing is imported here, so that ``python -m uavsim.train --help`` loads no torch.
"""
