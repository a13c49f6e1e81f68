"""The hole agent in the pipeline: the decomposition stage's chooser hook, the agent's chooser
(seen as the environment sees, a random but real network), ``decompose="agent"``, missing
weights, and ``python -m agents.evaluate hole``."""

import json

import numpy as np
import pytest
import torch

import dmsh_cad
from agents.envs.hole_env import HoleEnv, observe
from agents.hole.chooser import WEIGHTS_ENV, AgentHoleChooser, load_chooser
from agents.hole.domains import holed_domain, save_domains
from agents.hole.networks import HoleActor, HoleConfig, HolePolicy, save_actor
from dmsh_cad.decompose import decompose, evaluate_hole_cut, geometric_hole_cut

N = 24


def circle(x, y, r, n=N):
    t = np.linspace(0, 2 * np.pi, n, endpoint=False)
    return np.c_[x + r * np.cos(t), y + r * np.sin(t)]


OUTER = np.array([[0.0, 0.0], [4.0, 0.0], [4.0, 3.0], [0.0, 3.0]])
HOLES = [circle(1.0, 1.5, 0.4), circle(2.8, 1.4, 0.5)]


def plate():
    """A 10 x 6 plate with four bolt holes near its corners and a bore in the middle."""
    holes = [circle(1.5, 1.5, 0.6, 48), circle(8.5, 1.5, 0.6, 48), circle(1.5, 4.5, 0.6, 48),
             circle(8.5, 4.5, 0.6, 48), circle(5.0, 3.0, 1.3, 48)]
    return holed_domain([(0, 0), (10, 0), (10, 6), (0, 6)], holes, 0.3, "plate")


@pytest.fixture(scope="module")
def weights(tmp_path_factory):
    """A randomly initialised HoleActor (an untrained network), saved as training saves one."""
    torch.manual_seed(0)
    config = HoleConfig()
    path = tmp_path_factory.mktemp("hole") / "hole.pt"
    save_actor(HoleActor(config).state_dict(), path, config, {"command": "random init (test)"})
    return path


class Recording:
    """A HolePolicy that keeps the observations it is shown and the actions it gives."""

    def __init__(self, policy):
        self.policy, self.seen = policy, []
        self.actor, self.generator = policy.actor, policy.generator

    def act(self, obs, deterministic=True, n=1):
        a = self.policy.act(obs, deterministic, n)
        if deterministic:
            self.seen.append((obs.copy(), np.array(a)))
        return a


def test_the_default_chooser_is_the_geometric_one():
    d = plate()
    base = decompose(d.points, d.loops, d.size)
    asked = []

    def chooser(points, loops, hole, size, *, used, corner):
        asked.append(hole)
        assert not used.flags.writeable  # the stage's own marks are not the chooser's to set
        return geometric_hole_cut(points, loops, hole, size, used=used, corner=corner)

    same = decompose(d.points, d.loops, d.size, hole_chooser=chooser)
    assert same.cuts == base.cuts and same.kinds == base.kinds
    assert all(np.array_equal(a, b) for x, y in zip(same.blocks, base.blocks) for a, b in zip(x, y))
    assert len(asked) == 5 and len(base.cuts) >= 10  # every hole asked for once, every hole cut
    # the chooser decides: one that never cuts leaves every hole where it is
    kept = decompose(d.points, d.loops, d.size, reflex=False, hole_chooser=lambda *a, **k: None)
    assert kept.cuts == () and len(kept.blocks[0]) == 6
    # a chooser's cut is checked: an invalid one (two rays on one angle) is refused
    bad = evaluate_hole_cut(d.points, d.loops, 5, d.size, (0.0, 0.0))
    assert not bad.valid
    with pytest.raises(dmsh_cad.OptionError, match="not a valid cut"):
        decompose(d.points, d.loops, d.size, hole_chooser=lambda *a, **k: bad)


def test_the_agent_sees_and_cuts_as_the_environment(weights):
    d = plate()
    policy = Recording(HolePolicy.load(weights))
    chooser = AgentHoleChooser(policy)
    dec = decompose(d.points, d.loops, d.size, reflex=False, hole_chooser=chooser)
    decisions = list(chooser.decisions.values())
    assert len(policy.seen) == len(decisions) == 5
    # this random network (torch seed 0) cuts two holes itself; three fall back
    assert sorted(x.source for x in decisions) == ["agent"] * 2 + ["fallback"] * 3
    env = HoleEnv()
    obs, _ = env.reset(options={"domain": d})
    for (seen, action), decision in zip(policy.seen, decisions):
        assert np.array_equal(seen, obs)  # the same views of the same state
        # the agent's own action where it was valid, else the geometric chooser's (the expert)
        obs, *_ = env.step(action if decision.source == "agent" else env.expert_action())
    assert env.target is None
    assert sorted(env.cuts) == sorted(dec.cuts)
    info = chooser.info()
    assert info["holes_by_agent"] + info["fallbacks"] == 5 and info["decisions"] == 5
    assert info["holes_by_agent"] == sum(x.source == "agent" for x in decisions)


def test_sampled_candidates_are_a_function_of_the_state(weights):
    d = plate()
    one, two = load_chooser(weights, samples=4), load_chooser(weights, samples=4)
    a = decompose(d.points, d.loops, d.size, reflex=False, hole_chooser=one)
    one.policy.generator.manual_seed(12345)  # the shared policy's stream moved: no matter
    b = decompose(d.points, d.loops, d.size, reflex=False, hole_chooser=two)
    assert a.cuts == b.cuts and len(a.cuts) == 10
    assert one.info()["samples"] == 4
    # a deterministic chooser asks the network once per hole, a sampling one K more actions
    obs = observe(d.points, d.loops, 1)
    assert one.policy.act(obs, deterministic=False, n=4).shape == (4, 2)


def test_mesh_polygon_with_the_agent(weights, monkeypatch):
    monkeypatch.setenv(WEIGHTS_ENV, str(weights))
    mesh = dmsh_cad.mesh_polygon(OUTER, HOLES, size=0.2, decompose="agent").validate()
    n_boundary = sum(len(lp) for lp in dmsh_cad.planar.prepare_region(OUTER, HOLES, 0.2)[1])
    assert mesh.quads.shape[1] == 4 and mesh.quality()["min"] > 0
    made = {b["made"] for b in mesh.info["blocks"]}
    assert "hole cut" in made and "whole face" not in made  # the cuts were kept
    info = mesh.info["hole_agent"]
    assert info["weights"] == str(weights) and info["samples"] == 0
    assert info["holes_by_agent"] + info["fallbacks"] == 2 == info["decisions"]
    assert len(mesh.points) > n_boundary
    geometric = dmsh_cad.mesh_polygon(OUTER, HOLES, size=0.2, decompose="geometric")
    assert "hole_agent" not in geometric.info
    assert np.array_equal(mesh.points[:n_boundary], geometric.points[:n_boundary])


def test_mesh_shape_with_the_agent(weights, monkeypatch):
    cq = pytest.importorskip("cadquery")
    monkeypatch.setenv(WEIGHTS_ENV, str(weights))
    plate = cq.Workplane().box(10, 6, 1).faces(">Z").workplane().pushPoints([(-2.5, 0), (2.5, 0)]).hole(1.5)
    mesh = dmsh_cad.mesh_shape(plate, size=0.5, workers=1, decompose="agent").validate(closed=True)
    assert mesh.info["decompose"] == "agent" and mesh.info["cuts"] == 8
    info = mesh.info["hole_agent"]
    # two holes in each of the two plane faces (one frame, one decision each), all kept
    assert info["holes_by_agent"] + info["fallbacks"] == 4 and info["decisions"] == 2


def test_missing_weights_say_what_to_do(tmp_path, monkeypatch, capsys):
    missing = tmp_path / "nowhere" / "hole.pt"
    monkeypatch.setenv(WEIGHTS_ENV, str(missing))
    with pytest.raises(dmsh_cad.DependencyMissing) as exc:
        dmsh_cad.mesh_polygon(OUTER, HOLES, size=0.15, decompose="agent")
    assert str(missing) in str(exc.value) and "python -m agents.train hole" in str(exc.value)
    domain = tmp_path / "plate.json"
    domain.write_text(json.dumps({"outer": OUTER.tolist(), "holes": [h.tolist() for h in HOLES]}))
    from dmsh_cad.cli import main

    assert main(["mesh", str(domain), "--size", "0.15", "--decompose", "agent"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "python -m agents.train hole" in err


def test_evaluate_hole_prints_the_table(weights, tmp_path, capsys):
    from agents.evaluate import main

    cache = tmp_path / "corpus.npz"
    save_domains(cache, [holed_domain(OUTER, HOLES, 0.25, "plate:face0")], failed="{}")
    out_json, out_csv = tmp_path / "hole.json", tmp_path / "hole.csv"
    args = ["hole", "--domains", "3", "--weights", str(weights), "--cache", str(cache),
            "--json", str(out_json), "--csv", str(out_csv), "--quiet"]
    assert main(args) == 0
    lines = capsys.readouterr().out.splitlines()
    head = next(i for i, ln in enumerate(lines) if ln.split()[:3] == ["set", "method", "n"])
    rows = [ln.split() for ln in lines[head + 1 : head + 7]]
    assert [(r[0], r[1], r[2]) for r in rows] == [
        (s, m, n) for s, n in (("generated", "3"), ("corpus", "1")) for m in ("agent", "geometric", "none")
    ]
    summary = json.loads(out_json.read_text())["sets"]
    for name in ("generated", "corpus"):
        geo, none, agent = (summary[name][m] for m in ("geometric", "none", "agent"))
        assert geo["success"] == 1.0 and none["success"] == 0.0 and none["blocks"] == 1.0
        assert geo["meshed"] == 1.0 and 0.0 < geo["sj_min"] <= geo["sj_mean"] <= 1.0
        assert geo["min_angle"] >= 30.0 and 0.0 < none["convexity"] < geo["convexity"] <= 1.0
        assert agent["agent"] + agent["fallback"] >= 1
    assert len(out_csv.read_text().splitlines()) == 1 + 3 * 4
