"""Seeding helpers: block-drawn uniforms are exactly the generator's one-by-one draws."""

from __future__ import annotations

import numpy as np
import pytest

from ctaf.seeding import BlockUniforms, episode_rng, uniform_list


@pytest.mark.parametrize("block", [8, 64, BlockUniforms.BLOCK])
@pytest.mark.parametrize("seed", range(6))
def test_block_uniforms_match_one_by_one_draws_and_leave_the_generator_alike(
        seed, block, monkeypatch):
    monkeypatch.setattr(BlockUniforms, "BLOCK", block)  # small blocks: many refills
    plain = np.random.default_rng(seed)
    wrapped_rng = np.random.default_rng(seed)
    blocks = BlockUniforms.wrap(wrapped_rng)
    assert isinstance(blocks, BlockUniforms)
    ops = np.random.default_rng(1000 + seed)
    for _ in range(3000):  # several blocks even at the default size, other draws between
        op = int(ops.integers(6))
        if op <= 2:
            assert blocks.random() == plain.random()
        elif op == 3:
            k = int(ops.integers(1, 9))
            assert uniform_list(blocks, k) == plain.random(k).tolist()
        elif op == 4:
            assert blocks.binomial(3, 0.4) == plain.binomial(3, 0.4)
        else:
            assert blocks.integers(2 ** 32) == plain.integers(2 ** 32)
    blocks.sync()
    assert wrapped_rng.bit_generator.state == plain.bit_generator.state
    assert blocks.bit_generator is wrapped_rng.bit_generator  # plain attributes pass through
    assert wrapped_rng.integers(2 ** 32) == plain.integers(2 ** 32)  # 32-bit cache kept


def test_other_bit_generators_are_left_alone():
    rng = np.random.Generator(np.random.MT19937(3))  # its doubles use two 32-bit draws
    assert BlockUniforms.wrap(rng) is rng
    assert uniform_list(rng, 3) == np.random.Generator(np.random.MT19937(3)).random(3).tolist()


def test_planner_leaves_its_generator_as_plain_draws_would(monkeypatch, urban_model):
    from ctaf.planning.config import DPWConfig
    from ctaf.planning.mcts import DPWPlanner

    state = urban_model.belief(urban_model.initial_state())
    cfg = DPWConfig(n_iterations=120, depth=5)
    fast_rng = episode_rng(3, 0)
    fast = DPWPlanner(urban_model, cfg).plan(state, fast_rng)
    monkeypatch.setattr(BlockUniforms, "wrap", classmethod(lambda cls, rng: rng))
    plain_rng = episode_rng(3, 0)
    plain = DPWPlanner(urban_model, cfg).plan(state, plain_rng)
    assert fast == plain
    assert fast_rng.bit_generator.state == plain_rng.bit_generator.state


def test_episode_generators_are_the_spawned_children():
    """A worker derives episode i's generator alone; it is child i of the run's seed."""
    spawned = [np.random.default_rng(s) for s in np.random.SeedSequence(7).spawn(5)]
    for i, rng in enumerate(spawned):
        assert rng.random() == episode_rng(7, i).random()
