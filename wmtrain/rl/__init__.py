"""PPO plumbing shared by stage 1 (``wmtrain.ppo``) and stage 2 (``wmtrain.finetune``).

``config`` (runner settings), ``rsl_adapter`` (every rsl_rl internal we touch), ``checkpoints`` (a run's
``model_<it>.pt`` files), ``rollout`` (evaluation roll-outs), ``export`` (the deployable actor),
``distributed`` (torchrun ranks) and ``training`` (the training tail both stages share).
"""
