"""Every rsl_rl internal the trainer touches, one test each (see ``wmtrain/rl/rsl_adapter.py``).

An rsl-rl-lib upgrade that changes one of them fails here, by name, rather than somewhere inside a training run.
"""

from __future__ import annotations

import dataclasses
import os
import types

import pytest
import torch
from test_env import make_env, quiet_cfg

from wmlabel.errors import InputError
from wmtrain.rl import rsl_adapter as rsl
from wmtrain.rl.checkpoints import checkpoints
from wmtrain.rl.config import PPOConfig
from wmtrain.rl.update_threads import ThreadChooser
from wmtrain.runs import make_runner

pytestmark = pytest.mark.usefixtures("one_torch_thread")

TINY = PPOConfig(
    num_steps_per_env=4,
    num_mini_batches=1,
    num_learning_epochs=1,
    save_interval=1,
    actor_hidden_dims=(16,),
    critic_hidden_dims=(16,),
)


def _runner(g1, log_dir=None, cfg=TINY):
    return make_runner(make_env(g1, quiet_cfg(), num_envs=2, num_frames=20), cfg, log_dir, "cpu", quiet=True)


def test_supported_version():
    assert rsl.RSL_RL_MAJOR in rsl.SUPPORTED_MAJORS
    assert rsl.RSL_RL_VERSION.startswith(f"{rsl.RSL_RL_MAJOR}.")


@pytest.mark.parametrize("world", ["1", "2"])
def test_configure_multi_gpu_sets_what_the_base_class_sets(monkeypatch, world):
    """Our override of ``_configure_multi_gpu`` fills the same attributes and ``cfg["multi_gpu"]`` keys as rsl_rl's."""
    calls = []
    monkeypatch.setenv("WORLD_SIZE", world)
    monkeypatch.setenv("RANK", "0")
    monkeypatch.setenv("LOCAL_RANK", "0")
    monkeypatch.setattr(torch.distributed, "is_initialized", lambda: False)
    monkeypatch.setattr(torch.distributed, "init_process_group", lambda **kw: calls.append(kw))
    monkeypatch.setattr(torch.cuda, "set_device", lambda i: None)
    ours = types.SimpleNamespace(cfg={}, device="cpu")
    rsl.DistributedRunner._configure_multi_gpu(ours)
    theirs = types.SimpleNamespace(cfg={}, device="cuda:0")  # rsl_rl insists on cuda:<local_rank>
    rsl.OnPolicyRunner._configure_multi_gpu(theirs)
    assert vars(ours).keys() == vars(theirs).keys()
    for name in ("gpu_world_size", "gpu_global_rank", "gpu_local_rank", "is_distributed"):
        assert getattr(ours, name) == getattr(theirs, name)
    assert ours.cfg == theirs.cfg
    if world == "2":
        assert [c["backend"] for c in calls] == ["gloo", "nccl"]  # ours on the CPU, rsl_rl's always NCCL
        assert set(ours.cfg["multi_gpu"]) == {"global_rank", "local_rank", "world_size"}


def test_model_modules_are_the_saved_and_optimised_models(g1, tmp_path):
    runner = _runner(g1, tmp_path)
    actor, critic = rsl.model_modules(runner.alg)
    runner.learn(1)
    ck = rsl.read_checkpoint(tmp_path / "model_0.pt")
    assert ck[rsl.ACTOR_STATE].keys() == actor.state_dict().keys()
    assert ck[rsl.CRITIC_STATE].keys() == critic.state_dict().keys()
    assert rsl.OPTIMIZER_STATE in ck and ck[rsl.ITERATION] == 0
    optimised = {id(p) for g in runner.alg.optimizer.param_groups for p in g["params"]}
    assert {id(p) for p in actor.parameters()} <= optimised and {id(p) for p in critic.parameters()} <= optimised


def test_mlp_state_dict_key_names(g1):
    runner = _runner(g1)
    actor, critic = rsl.model_modules(runner.alg)
    obs = runner.env.get_observations()
    width_actor = obs["actor"].shape[-1]
    for model, width in ((actor, width_actor), (critic, width_actor + obs["privileged"].shape[-1])):
        state = model.state_dict()
        assert state[rsl.FIRST_LAYER_WEIGHT].shape == (16, width)
        for key, _ in rsl.NORMALIZER_STATS:
            assert state[key].shape[-1] == width


def test_checkpoint_numbering_and_the_iteration_counter(g1, tmp_path):
    run = tmp_path / "run"
    runner = _runner(g1, run)
    assert rsl.iterations_done(runner) == 0
    runner.learn(2)
    assert [p.name for p in checkpoints(run)] == [rsl.checkpoint_name(0), rsl.checkpoint_name(1)]
    assert rsl.iterations_done(runner) == 2 and rsl.read_checkpoint(checkpoints(run)[-1])[rsl.ITERATION] == 1
    resumed = _runner(g1, run)
    assert rsl.load_checkpoint(resumed, checkpoints(run)[-1]) == 2
    resumed.learn(1)  # continues the numbering: no gap, no overwrite
    assert [p.name for p in checkpoints(run)][-1] == "model_2.pt" and rsl.iterations_done(resumed) == 3
    rsl.set_next_iteration(resumed, 7)
    resumed.learn(1)
    assert checkpoints(run)[-1].name == "model_7.pt" and rsl.iterations_done(resumed) == 8
    assert rsl.checkpoint_iteration(run / "model_7.pt") == 7 and rsl.checkpoint_iteration(run / "model_x.pt") is None


def test_learning_rate_is_the_adaptive_schedules_state(g1, tmp_path):
    runner = _runner(g1, tmp_path / "run")
    rsl.set_learning_rate(runner.alg, 3.3e-4)
    actor_group, critic_group = runner.alg.optimizer.param_groups  # the critic has its own rate (the default)
    assert actor_group["lr"] == pytest.approx(3.3e-4) and critic_group["lr"] == pytest.approx(1e-3)
    runner.learn(1)  # the adaptive schedule moves PPO.learning_rate and writes it to the actor's group only
    lr = runner.alg.learning_rate
    assert lr != pytest.approx(1e-3) and actor_group["lr"] == pytest.approx(lr)
    assert critic_group["lr"] == pytest.approx(1e-3)
    ck = rsl.read_checkpoint(checkpoints(tmp_path / "run")[-1])
    assert rsl.checkpoint_learning_rate(ck) == pytest.approx(lr)


def test_normaliser_is_fixed_between_rollout_and_update(g1, monkeypatch):
    """rsl_rl 6 updates the observation normaliser once per iteration, after the PPO epochs: the update's first
    mini-batch sees the rollout's policy exactly (KL 0), so the adaptive schedule's KL measures gradient steps
    only (docs/results.md, "Why the learning rate sits at its floor")."""
    from rsl_rl.models import MLPModel

    kls = []
    original = MLPModel.get_kl_divergence

    def recording(model, old, new):
        out = original(model, old, new)
        kls.append(float(out.mean()))
        return out

    monkeypatch.setattr(MLPModel, "get_kl_divergence", recording)
    shared = PPOConfig(**{**TINY.__dict__, "critic_learning_rate": 0.0})  # rsl_rl's own schedule measures the KL
    runner = _runner(g1, cfg=shared)  # 2 environments x 4 steps, one mini-batch per update
    norm = rsl.model_modules(runner.alg)[0].obs_normalizer
    runner.learn(1)
    assert int(norm.count) == 2 * TINY.num_steps_per_env  # one update of the statistics per iteration
    std_after_first = norm.std.clone()
    runner.learn(1)
    assert kls == [0.0, 0.0]  # neither the first (identity) nor a fitted normaliser moves the rollout policy
    assert not torch.equal(norm.std, std_after_first)  # ... and it is updated, after the update


@pytest.mark.parametrize("lr", [None, 1e-3])
def test_default_learning_rate_keeps_the_first_update_near_the_kl_target(g1, monkeypatch, lr):
    """The first update (normaliser not yet fitted, 765 raw inputs) at the default learning rate stays within
    10x the adaptive schedule's KL target; at BeyondMimic's 1e-3 it overshoots it (docs/results.md)."""
    from rsl_rl.models import MLPModel

    kls = []
    original = MLPModel.get_kl_divergence

    def recording(model, old, new):
        out = original(model, old, new)
        kls.append(float(out.mean()))
        return out

    monkeypatch.setattr(MLPModel, "get_kl_divergence", recording)
    torch.manual_seed(0)
    cfg = PPOConfig() if lr is None else PPOConfig(learning_rate=lr)
    runner = make_runner(make_env(g1, quiet_cfg(), num_envs=8, num_frames=40), cfg, None, "cpu", quiet=True)
    runner.learn(1)
    assert (max(kls) < 10 * cfg.desired_kl) == (lr is None)


def test_ppo_config_from_a_run_json_table_refuses_unknown_keys_and_bad_values(tmp_path):
    import json

    table = json.loads(json.dumps(dataclasses.asdict(TINY)))  # as run.json stores it: tuples become lists
    assert PPOConfig.from_dict(table) == TINY and PPOConfig.from_dict(table).actor_hidden_dims == (16,)
    run_json = tmp_path / "run.json"
    with pytest.raises(InputError, match=r"unknown key 'learning_rte' in \[PPO config\] \(known: .*learning_rate"):
        PPOConfig.from_dict({**table, "learning_rte": 1e-3}, run_json)
    with pytest.raises(InputError, match="num_steps_per_env must be a positive integer") as e:
        PPOConfig.from_dict({**table, "num_steps_per_env": 0}, run_json)
    assert e.value.path == run_json
    with pytest.raises(InputError, match=r"\[PPO config\]: invalid literal") as e:
        PPOConfig.from_dict({**table, "actor_hidden_dims": ["x"]}, run_json)
    assert e.value.path == run_json


def test_actor_export_without_onnx_warns_and_keeps_torchscript(g1, tmp_path, monkeypatch):
    import json

    from wmlabel.log import WeightlessWarning
    from wmtrain.rl.export import export_actor

    runner = _runner(g1)

    def no_onnx(*_args, **_kwargs):
        raise RuntimeError("no exporter")

    monkeypatch.setattr(runner, "export_policy_to_onnx", no_onnx)
    with pytest.warns(WeightlessWarning, match=r"ONNX export failed \(no exporter\); TorchScript written"):
        files = export_actor(runner, runner.env, tmp_path)
    assert [p.name for p in files] == ["policy.pt", "policy.json"] and not (tmp_path / "exported/policy.onnx").exists()
    desc = json.loads((tmp_path / "exported/policy.json").read_text())
    assert desc["joint_names"] == list(g1.joint_names) and len(desc["action_scale_rad"]) == g1.num_dof


def _rollout_noise(dist, steps: int, shape=(2048, 3)) -> torch.Tensor:
    """(steps, *shape) standardised samples ε_t = (a_t − μ) / σ of ``dist`` drawn as in a rollout."""
    mean, std = torch.full(shape, 0.3), 0.5
    out = []
    with torch.inference_mode():
        for _ in range(steps):
            dist.update(mean)
            dist.std_param.data.fill_(std)
            out.append((dist.sample() - mean) / std)
    return torch.stack(out)


@pytest.mark.parametrize("rho", [0.0, 0.9])
def test_correlated_gaussian_keeps_the_marginal_and_correlates_successive_samples(rho):
    torch.manual_seed(0)
    dist = rsl.CorrelatedGaussian(3, init_std=0.5, noise_correlation=rho)
    eps = _rollout_noise(dist, 60)[10:]  # past the start-up of the AR(1) process
    assert abs(float(eps.std()) - 1.0) < 0.03  # each step is still N(μ, σ²): PPO's ratio stays exact per step
    assert abs(float(eps.mean())) < 0.03
    lag1 = float((eps[1:] * eps[:-1]).mean() / eps.var())
    assert abs(lag1 - rho) < 0.03


def test_correlated_gaussian_update_samples_leave_the_rollout_noise_alone():
    torch.manual_seed(0)
    dist = rsl.CorrelatedGaussian(3, init_std=0.5, noise_correlation=0.99)
    first = _rollout_noise(dist, 1)[0]
    dist.update(torch.zeros(7, 3, requires_grad=True))  # a PPO mini-batch: gradients on, another shape
    dist.sample()
    second = _rollout_noise(dist, 1)[0]
    assert float(torch.corrcoef(torch.stack([first.flatten(), second.flatten()]))[0, 1]) > 0.95


def test_ppo_config_selects_the_correlated_gaussian(g1):
    runner = _runner(g1, cfg=PPOConfig(**{**TINY.__dict__, "noise_correlation": 0.8}))
    dist = runner.alg.actor.distribution
    assert isinstance(dist, rsl.CorrelatedGaussian) and dist.noise_correlation == 0.8
    white = _runner(g1, cfg=PPOConfig(**{**TINY.__dict__, "noise_correlation": 0.0})).alg.actor.distribution
    assert type(white) is not rsl.CorrelatedGaussian
    with pytest.raises(InputError, match="noise_correlation"):
        PPOConfig(noise_correlation=1.0)


@pytest.mark.parametrize("kl_stop", [0.0, 1.5])
def test_kl_stop_bounds_how_far_one_update_moves_the_policy(g1, kl_stop):
    """With a step size the schedule cannot bring down in time (here fixed, as the adaptive one is at its 1e-5
    floor), rsl_rl's 5 epochs x 4 mini-batches move the policy several times the KL target from the rollout's;
    the KL stop ends the update near kl_stop x desired_kl (docs/results.md "Keeping what is learned")."""
    torch.manual_seed(0)
    cfg = PPOConfig(num_steps_per_env=8, learning_rate=3e-5, schedule="fixed", kl_stop=kl_stop, desired_kl=0.01,
                    actor_hidden_dims=(32,), critic_hidden_dims=(32,), save_interval=10**6,
                    obs_normalization=False)  # the normaliser refits after the update: measure the steps alone
    runner = make_runner(make_env(g1, quiet_cfg(), num_envs=8, num_frames=40), cfg, None, "cpu", quiet=True)
    alg = runner.alg
    seen = {}
    update = alg.update

    def capturing():
        st = alg.storage
        seen["obs"] = st.observations.flatten(0, 1).clone()
        seen["old"] = tuple(p.flatten(0, 1).clone() for p in st.distribution_params)
        return update()

    alg.update = capturing
    runner.learn(1)
    with torch.no_grad():
        alg.actor(seen["obs"], stochastic_output=True)
        kl = float(alg.actor.get_kl_divergence(seen["old"], alg.actor.output_distribution_params).mean())
    limit = 1.5 * cfg.desired_kl
    if kl_stop:
        assert 1 <= alg.update_steps < cfg.num_learning_epochs * cfg.num_mini_batches
        assert kl < 3 * limit  # the limit plus the one mini-batch step taken after it was crossed (measured 0.030)
    else:
        assert alg.update_steps == cfg.num_learning_epochs * cfg.num_mini_batches
        assert kl > 3 * limit  # what the stop prevents (measured 0.072)


def test_a_kl_stop_above_twice_the_target_lowers_the_adaptive_rate(g1):
    """The adaptive schedule only sees the mini-batches that run (KL below the stop's limit), so it could only
    raise the rate; the stop itself applies rsl_rl's rule (lr / 1.5 above 2 x desired_kl)."""
    torch.manual_seed(0)
    cfg = PPOConfig(num_steps_per_env=8, learning_rate=1e-3, kl_stop=1.5, actor_hidden_dims=(32,),
                    critic_hidden_dims=(32,), save_interval=10**6, obs_normalization=False)
    runner = make_runner(make_env(g1, quiet_cfg(), num_envs=8, num_frames=40), cfg, None, "cpu", quiet=True)
    runner.learn(1)
    assert runner.alg.update_steps == 1 and runner.alg.update_kl > 2 * cfg.desired_kl  # one step overshot
    assert runner.alg.learning_rate == pytest.approx(1e-3 / 1.5)


def _one_update_with_critic_rate(g1, critic_lr):
    """One iteration whose actor stops after its first step (lr 1e-3 overshoots the KL limit); returns the
    algorithm, the critic's squared error on the rollout's returns before and after, and the actor's first weight
    at each optimiser step."""
    torch.manual_seed(0)
    cfg = PPOConfig(num_steps_per_env=8, learning_rate=1e-3, kl_stop=1.5, critic_learning_rate=critic_lr,
                    actor_hidden_dims=(32,), critic_hidden_dims=(32,), save_interval=10**6, obs_normalization=False,
                    clip_value_loss=False)  # the clip would cap each value's move at 0.2 whatever the steps
    runner = make_runner(make_env(g1, quiet_cfg(), num_envs=8, num_frames=40), cfg, None, "cpu", quiet=True)
    alg = runner.alg
    seen = {"actor": []}
    update, step = alg.update, alg.optimizer.step

    def capturing():
        st = alg.storage
        seen["obs"], seen["returns"] = st.observations.flatten(0, 1).clone(), st.returns.flatten(0, 1).clone()
        with torch.no_grad():
            seen["before"] = float((alg.critic(seen["obs"]) - seen["returns"]).pow(2).mean())
        return update()

    def stepping():
        seen["actor"].append(next(alg.actor.parameters()).detach().clone())
        return step()

    alg.update, alg.optimizer.step = capturing, stepping
    runner.learn(1)
    with torch.no_grad():
        after = float((alg.critic(seen["obs"]) - seen["returns"]).pow(2).mean())
    return alg, cfg, seen["before"], after, seen["actor"]


def test_the_critic_keeps_training_after_the_actors_kl_stop(g1):
    """With its own rate the critic takes every planned mini-batch although the actor stopped after its first
    (value loss only: the actor does not move after the stop); with rsl_rl's shared rate it stops with the actor,
    and fits the returns far less in the same update."""
    own, cfg, before_own, after_own, actor_own = _one_update_with_critic_rate(g1, 1e-3)
    shared, _, before_shared, after_shared, _ = _one_update_with_critic_rate(g1, 0.0)
    planned = cfg.num_learning_epochs * cfg.num_mini_batches
    assert own.update_steps == 1 and shared.update_steps == 1  # both actors overshot on their first step
    assert own.critic_steps == planned and len(own.optimizer.param_groups) == 2
    assert shared.critic_steps == 1 and len(shared.optimizer.param_groups) == 1
    assert not any(not torch.equal(a, b) for a, b in zip(actor_own[1:], actor_own[2:]))  # critic-only steps
    assert before_own == pytest.approx(before_shared)
    assert after_own < 0.5 * after_shared


def test_the_update_takes_its_own_threads_and_gives_the_callers_back(g1):
    """Collection runs with the caller's torch threads (the physics has the cores); the PPO update, while the
    physics idles, with ``update_threads``; afterwards the caller's setting is back. With 0 the first two updates
    probe one thread and every core."""
    seen = {}
    for fixed in (2, 0):
        runner = _runner(g1, cfg=dataclasses.replace(TINY, update_threads=fixed))
        alg, step, seen[fixed] = runner.alg, runner.alg.optimizer.step, []

        def stepping(alg=alg, step=step, out=seen[fixed]):
            out.append((alg.threads.count, torch.get_num_threads()))
            return step()

        alg.optimizer.step = stepping
        runner.learn(2)
        assert torch.get_num_threads() == 1  # the one_torch_thread fixture's setting
    assert {n for _, n in seen[2]} == {2}
    assert {n for k, n in seen[0] if k == 0} == {1} and {n for k, n in seen[0] if k == 1} == {os.cpu_count()}


def test_the_thread_chooser_keeps_the_faster_and_measures_again():
    """One thread and every core are each timed once per period; the faster is kept until the next probes."""
    ch = ThreadChooser(0, cores=4, period=5)
    times = {1: 2.0, 4: 1.0}  # an idle machine: every core is faster
    used = []
    for _ in range(10):
        n = ch.threads()
        used.append(n)
        ch.record(n, times[n])
        if ch.count == 5:
            times = {1: 1.0, 4: 3.0}  # another job takes a core
    assert used == [1, 4, 4, 4, 4, 1, 4, 1, 1, 1]


def test_the_thread_chooser_measures_again_at_once_when_the_kept_choice_slows_down():
    """A job that takes a core in mid-period makes every core far slower than one thread was: the chooser does not
    wait for the period's end to probe again."""
    ch = ThreadChooser(0, cores=2, period=50)
    times = {1: 2.0, 2: 1.0}
    used = []
    for i in range(8):
        if i == 3:
            times = {1: 2.0, 2: 9.0}  # every core now waits for the busy one
        n = ch.threads()
        used.append(n)
        ch.record(n, times[n])
    assert used == [1, 2, 2, 2, 1, 2, 1, 1]
    assert ThreadChooser(3, cores=4).threads() == 3 and ThreadChooser(0, cores=1).candidates() == (1,)
    with pytest.raises(ValueError):
        ThreadChooser(-1)


def test_update_threads_must_be_a_count():
    with pytest.raises(InputError, match="update_threads"):
        PPOConfig(update_threads=-1)
    assert PPOConfig().update_threads == 0
