"""AgentView: read-only, own rows only, and its DEL model agrees with the particles."""

import numpy as np
import pettingzoo
import pytest

from epizoo.epistemic.logic import B, K, status


@pytest.mark.parametrize("preset", ["coverage", "multi_task", "hetero"])
def test_del_model_answers_k_and_b_queries_as_the_particles_do(preset):
    env = pettingzoo.make("parallel", "epizoo/gossip-v0", scenario=preset, action_mode="macro",
                          n_faults=1, max_time=240.0)
    obs, infos = env.reset(seed=5)
    rng = np.random.default_rng(5)
    checked = 0
    while env.agents:
        for a in env.agents:
            v = env.agent_view(a)
            model, me = v.del_model(), v.index
            for j in range(len(v.alive)):
                live = np.flatnonzero(v.alive[j]) if j != me else [v.own_hypothesis]
                if len(live) == 0:
                    continue  # everything refuted: the view falls back to ignorance
                for b in range(len(v.hypotheses)):
                    assert model.holds(K(me, status(j, b))) == (list(live) == [b])
                    assert model.holds(B(me, status(j, b))) == (b == live[0])
                    for k in range(len(v.alive)):
                        model.holds(B(me, B(j, status(k, b))))  # in the fragment, answers
                checked += 1
        acts = {a: int(rng.choice(np.flatnonzero(obs[a]["action_mask"]))) for a in env.agents}
        obs, _, _, _, infos = env.step(acts)
    assert checked > 0


def test_views_are_read_only_snapshots():
    env = pettingzoo.make("parallel", "epizoo/gossip-v0", scenario="multi_task")
    env.reset(seed=0)
    v = env.agent_view("robot_1")
    with pytest.raises(ValueError):
        v.known_map[0, 0] = 1
    before = v.beliefs.copy()
    for _ in range(5):
        env.step({a: 1 for a in env.agents})
    assert np.array_equal(v.beliefs, before)  # a snapshot: it does not follow the env
    with pytest.raises(ValueError, match="unknown agent"):
        env.agent_view("robot_99")


def _proof_bound(known: np.ndarray) -> float:
    free = int((known == 0).sum())
    return free / max(free + int((known == -1).sum()), 1)


@pytest.mark.parametrize("model", ["rollout", "plan"])
def test_believed_coverage_adds_the_rollouts_sweeps_of_teammates_to_my_map(model):
    from epizoo.policies import make_env, make_team

    env = make_env("del", "multi_task", n_robots=3, belief_model=model)
    team = make_team("del", env)
    obs, _ = env.reset(seed=3)
    for policy in team.values():
        policy.reset(3)
    checked = above = 0
    while env.agents:
        w = env.world
        for a in env.agents:
            v = env.agent_view(a)
            i = v.index
            want = _proof_bound(v.known_map)
            if model == "rollout":
                swept = env._epi.rollout(w, i).swept_at(w.time)
                extra = (v.known_map == -1) & (swept >= 0) & (swept != i)
                free = int((v.known_map == 0).sum())
                want = (free + int(extra.sum())) / max(free + int((v.known_map == -1).sum()), 1)
                above += v.believed_coverage > _proof_bound(v.known_map) + 1e-12
            assert v.believed_coverage == pytest.approx(want, abs=1e-15)
            checked += 1
        acts = {a: team[a].act(obs[a], env.agent_view(a)) for a in env.agents}
        obs, *_ = env.step(acts)
    assert checked > 50
    if model == "rollout":  # disconnected teammates' predicted sweeps were counted
        assert above > 0


def test_del_refuses_a_believed_margin_outside_zero_one():
    from epizoo import policies

    spec = policies.make_env("del", "multi_task").spec
    with pytest.raises(ValueError, match="believed_margin=2"):
        policies.make("del", "robot_0", spec, believed_margin=2)
