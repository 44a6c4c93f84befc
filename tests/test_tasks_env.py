"""The task environments (cgps_sim.tasks): registration, env checker, rewards, truncation, vector envs, seeds."""
import subprocess
import sys

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env
from gymnasium.vector import SyncVectorEnv

import cgps_sim
from cgps_sim import frame as F
from cgps_sim.tasks import EPISODE_STEPS, EVAL_TICKS, KheperaAvoidEnv, KheperaDarkEnv, KheperaWallEnv

TASK_IDS = {"cgps/KheperaAvoid-v0": KheperaAvoidEnv, "cgps/KheperaDark-v0": KheperaDarkEnv,
            "cgps/KheperaWall-v0": KheperaWallEnv}


@pytest.mark.parametrize("env_id", sorted(TASK_IDS))
def test_env_checker(env_id):
    env = gym.make(env_id, render_mode="rgb_array")
    assert type(env.unwrapped) is TASK_IDS[env_id]
    check_env(env.unwrapped, skip_render_check=False)
    check_env(TASK_IDS[env_id](normalize_actions=False, normalize_obs=True))


@pytest.mark.parametrize("module", ["cgps", "cgps_sim"])
def test_registered_on_import_without_loading_pybullet(module):
    code = (f"import sys, gymnasium as gym, {module}\n"
            "ids = sorted(i for i in gym.registry if i.startswith('cgps/'))\n"
            "assert 'pybullet' not in sys.modules, 'pybullet imported eagerly'\n"
            "env = gym.make('cgps/KheperaWall-v0'); env.reset(seed=0)\n"
            "assert 'pybullet' in sys.modules\n"
            "print(' '.join(ids))\n")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert out.returncode == 0, out.stderr[-2000:]
    assert out.stdout.split() == sorted(cgps_sim.ENV_IDS)
    assert set(TASK_IDS) | {"cgps/Khepera-v0", "cgps/KheperaEval-v0"} <= set(out.stdout.split())


def test_episode_length_and_defaults():
    env = gym.make("cgps/KheperaAvoid-v0")
    u = env.unwrapped
    assert u.ticks_per_step == EVAL_TICKS == 30 and u.step_s == pytest.approx(0.3)
    assert u.max_steps == EPISODE_STEPS == 400  # 100 tournament cycles, 120 s
    env = gym.make("cgps/KheperaAvoid-v0", max_steps=4)
    env.reset(seed=0)
    flags = [env.step(env.action_space.sample())[2:4] for _ in range(4)]
    assert flags == [(False, False)] * 3 + [(False, True)]


def test_normalized_and_raw_actions():
    env = KheperaAvoidEnv(noise=False)
    assert env.action_space.low.tolist() == [-1, -1] and env.action_space.high.tolist() == [1, 1]
    env.reset(seed=0)
    obs, *_ = env.step([0.5, -0.25])       # half and a quarter of the top speed (20 units)
    assert obs[F.SPEED_LEFT] == 10 and obs[F.SPEED_RIGHT] == -5
    obs, *_ = env.step([0.04, 3.0])        # 0.8 units rounds to 1; beyond 1 is clipped
    assert obs[F.SPEED_LEFT] == 1 and obs[F.SPEED_RIGHT] == 20
    raw = KheperaAvoidEnv(noise=False, normalize_actions=False)
    assert raw.action_space.high.tolist() == [20, 20]
    raw.reset(seed=0)
    assert raw.step([10, -5])[0][[F.SPEED_LEFT, F.SPEED_RIGHT]].tolist() == [10, -5]
    with pytest.raises(ValueError, match="two numbers"):
        env.step([1.0])


def _check_terms(reward, info):
    assert reward == pytest.approx(sum(info["reward_terms"].values()))


def test_avoid_reward():
    env = KheperaAvoidEnv(noise=False)
    env.reset(seed=0)  # the start spot, heading north, the divider wall ahead
    obs, reward, _, _, info = env.step([1.0, 1.0])
    assert info["bumps"] == 0 and reward == pytest.approx(1.0)  # full speed, straight: 1
    assert info["task"] == "avoid" and info["measure"] == info["collisions"] == 0
    hit = None
    for _ in range(10):
        obs, reward, _, _, info = env.step([1.0, 1.0])
        _check_terms(reward, info)
        if info["bumps"]:
            hit = (reward, info)
            break
    assert hit is not None, "never reached the wall"
    reward, info = hit
    assert info["reward_terms"]["collisions"] == -10.0 * info["bumps"]
    assert info["reward_terms"]["contact"] < 0 and info["measure"] == info["collisions"] >= 1
    # pressed against it: contact costs every step, a collision every further second
    terms = [env.step([1.0, 1.0])[4]["reward_terms"] for _ in range(4)]
    assert all(t["contact"] == pytest.approx(-1.0) for t in terms)
    assert sum(t["collisions"] for t in terms) == -10.0
    env.reset(seed=0)
    obs, reward, _, _, info = env.step([1.0, 0.0])  # a turn pays less than going straight
    assert info["reward_terms"]["forward"] == pytest.approx(0.25)  # (1 + 0) / 2 * (1 - 1 / 2)


def test_dark_reward():
    env = KheperaDarkEnv(noise=False)
    obs, info = env.reset(seed=0, options={"pose": (150.0, 130.0, 0.0)})  # deep in the bay
    for k in range(3):
        obs, reward, _, _, info = env.step([0.0, 0.0])
        _check_terms(reward, info)
        assert info["in_dark"] and info["reward_terms"]["dark"] == pytest.approx(1.0)
        assert 0 < info["reward_terms"]["ambient"] <= 0.1
    assert info["measure"] == info["dark_s"] == pytest.approx(0.9)
    env.reset(seed=0)  # the start spot: lit
    obs, reward, _, _, info = env.step([0.0, 0.0])
    assert info["reward_terms"]["dark"] == 0 and reward < 0.05 and info["measure"] == 0


def test_wall_reward():
    env = KheperaWallEnv(noise=False)
    env.reset(seed=0, options={"pose": (400.0, 742.5, 0.0)})  # 20 mm below the north wall, facing east
    for _ in range(4):
        obs, reward, _, _, info = env.step([1.0, 1.0])
        _check_terms(reward, info)
        assert info["in_band"] and info["reward_terms"]["band"] == pytest.approx(1.0, abs=0.02)
    env.reset(seed=0, options={"pose": (400.0, 742.5, -np.pi / 2)})  # facing away from it
    rewards = []
    for _ in range(3):
        obs, reward, _, _, info = env.step([1.0, 1.0])
        rewards.append(reward)
    assert info["measure"] == info["band_exits"] == 1 and not info["in_band"]
    assert min(rewards) < -4.0  # the exit cost 5


def test_same_seed_same_trajectory():
    def run(seed):
        env = gym.make("cgps/KheperaAvoid-v0")
        env.action_space.seed(seed)
        obs, _ = env.reset(seed=seed)
        out = [obs]
        for _ in range(30):
            obs, reward, _, _, info = env.step(env.action_space.sample())
            out += [obs, np.array([reward]), np.array(info["pose"])]
        return np.concatenate([np.asarray(o, float).ravel() for o in out])

    a, b, c = run(3), run(3), run(4)
    assert (a == b).all() and not (a.shape == c.shape and (a == c).all())


def test_state_round_trip_keeps_the_rewards():
    env = KheperaWallEnv()
    env.reset(seed=5)
    for _ in range(5):
        env.step([0.8, 0.6])
    st = env.get_state()
    after = [env.step([0.9, 0.2])[1:] for _ in range(5)]
    env2 = KheperaWallEnv()
    env2.reset(seed=0)
    env2.set_state(st)
    again = [env2.step([0.9, 0.2])[1:] for _ in range(5)]
    assert [a[0] for a in after] == [a[0] for a in again]
    assert [a[3]["measure"] for a in after] == [a[3]["measure"] for a in again]


def test_sync_vector_env():
    envs = SyncVectorEnv([lambda: gym.make("cgps/KheperaDark-v0", max_steps=3) for _ in range(2)])
    obs, info = envs.reset(seed=[1, 2])
    assert obs.shape == (2, 20) and obs.dtype == np.int32
    truncs = []
    for _ in range(5):
        obs, reward, term, trunc, info = envs.step(envs.action_space.sample())
        assert reward.shape == (2,) and not term.any()
        truncs.append(trunc.tolist())
    assert truncs[2] == [True, True] and truncs[3] == [False, False]  # then the next episode
    assert set(info["task"]) == {"dark"}
    envs.close()


def test_normalized_observations():
    env = KheperaAvoidEnv(normalize_obs=True)
    obs, _ = env.reset(seed=0)
    assert obs.dtype == np.float32 and obs.shape == (18,) and env.observation_space.contains(obs)
    obs, *_ = env.step([1.0, -1.0])
    assert obs[-2:].tolist() == [1.0, -1.0] and env.observation_space.contains(obs)


def test_stable_baselines3_ppo_smoke():
    """Optional: stable-baselines3's PPO runs on a task env (skipped where sb3 is not installed)."""
    sb3 = pytest.importorskip("stable_baselines3")
    env = gym.make("cgps/KheperaAvoid-v0", normalize_obs=True, max_steps=32)
    model = sb3.PPO("MlpPolicy", env, n_steps=32, batch_size=16, n_epochs=1, seed=0, device="cpu")
    model.learn(total_timesteps=64)
    action, _ = model.predict(env.reset(seed=0)[0], deterministic=True)
    assert env.action_space.contains(np.asarray(action, dtype=np.float32))
