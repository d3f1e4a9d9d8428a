"""The benchmark suite, runner, report and CLI (multirotor_gym.benchmark) on a tiny subset."""

import json
import math

import numpy as np
import pytest

from multirotor_gym.benchmark import cli_main, get_suite, make_controller, run_suite
from multirotor_gym.benchmark.protocol import Controller
from multirotor_gym.benchmark.report import compact_table, compare_table, results_table, write_report
from multirotor_gym.benchmark.runner import _json_safe, load_results, save_results
from multirotor_gym.benchmark.scenario_env import make_scenario_env
from multirotor_gym.benchmark.suite import describe_suite, select

SHORT = ["hover-hold", "step-lateral-1m", "circle-fast", "forward-steps", "dryden-moderate"]
DUR = dict.fromkeys(SHORT, 0.5)


class Hover(Controller):
    """Every rotor at the same action (for protocol tests)."""

    name = "constant"

    def __init__(self, shape=None):
        self.shape = shape

    def reset(self, context):
        self.context = context

    def act(self, obs, state, reference):
        b, n = self.context.num_envs, self.context.spec.num_rotors
        return np.zeros(self.shape or (b, n))


def test_suite_declares_every_scenario_of_the_issue():
    names = [s.name for s in get_suite("standard-v0")]
    for name in (
        "hover-hold",
        "step-lateral-1m",
        "step-vertical-1m",
        "step-yaw-90",
        "tilt-recovery",
        "circle-slow",
        "circle-fast",
        "figure8-slow",
        "figure8-fast",
        "forward-steps",
        "gust-1cos",
        "dryden-light",
        "dryden-moderate",
        "dryden-severe",
        "mismatch-step",
        "rotor-fault-70",
        "battery-sag",
        "payload-change",
    ):
        assert name in names
    assert len(set(names)) == len(names)
    table = describe_suite()
    assert table.count("\n") == len(names) + 1
    forward = select("standard-v0", ["forward-steps"])[0]
    assert max(v for _, v in forward.airspeed_schedule) == 15.0


def test_scenario_env_starts_where_the_scenario_says():
    s = select("standard-v0", ["step-lateral-1m"])[0]
    env = make_scenario_env(s, "quad_x", 3)
    env.reset(seed=5)
    x = env.states
    assert np.allclose(x[:, 1], -1.0, atol=0.1) and np.allclose(x[:, 2], -10.0, atol=0.1)
    assert np.allclose(env.reference()["position"], [0.0, 0.0, -10.0])
    assert not np.allclose(x[0], x[1])  # repeats differ by their seeded perturbation
    c = select("standard-v0", ["circle-slow"])[0]
    env = make_scenario_env(c, "hex", 2)
    env.reset(seed=0)
    pos, vel, _ = c.reference_at(np.zeros(1))
    assert np.allclose(env.reference()["position"], pos) and np.allclose(env.reference()["velocity"], vel)
    f = select("standard-v0", ["forward-steps"])[0]
    env = make_scenario_env(f, "quad_x", 1)
    env.reset(seed=0)
    for _ in range(int(6.0 * 100) + 1):
        env.step(np.zeros((1, 4), dtype=np.float32))
    assert env.reference()["velocity"][0, 0] == 10.0


def test_run_is_deterministic_by_seed_and_json_round_trips(tmp_path):
    ctl = make_controller("cascaded")
    a = run_suite(ctl, "quad_x", scenarios=SHORT, repeats=2, seed=3, progress=False, durations=DUR)
    b = run_suite(ctl, "quad_x", scenarios=SHORT, repeats=2, seed=3, progress=False, durations=DUR)
    c = run_suite(ctl, "quad_x", scenarios=SHORT, repeats=2, seed=4, progress=False, durations=DUR)

    def same(x, y):  # NaN == NaN here
        return json.dumps(_json_safe(x)) == json.dumps(_json_safe(y))

    for name in SHORT:
        assert same(a["scenarios"][name]["episodes"], b["scenarios"][name]["episodes"])
        assert same(a["scenarios"][name]["trace"], b["scenarios"][name]["trace"])
    assert not same(a["scenarios"]["hover-hold"]["episodes"], c["scenarios"]["hover-hold"]["episodes"])
    assert len(a["scenarios"]["hover-hold"]["episodes"]) == 2
    path = tmp_path / "r.json"
    save_results(a, path)
    json.loads(path.read_text())  # strict JSON: NaN written as null
    loaded = load_results(path)
    assert loaded["scenarios"].keys() == a["scenarios"].keys()
    m = loaded["scenarios"]["step-lateral-1m"]["metrics"]
    assert m["crash"]["mean"] == 0.0
    assert "needs set_parameter" not in results_table([loaded])


def test_parameter_changes_in_flight():
    from multirotor_gym.physics.params import PARAMETERS

    def run_to(name, seconds, vehicle="quad_x"):
        env = make_scenario_env(select("standard-v0", [name])[0], vehicle, 2)
        env.reset(seed=0)
        n = env.batch.num_rotors
        for _ in range(int(round(seconds * 100))):
            env.step(np.zeros((2, n), dtype=np.float32))
        sim = env.batch.sim
        return sim.params, sim.base_params, PARAMETERS.sized(N=n)

    prm, base, layout = run_to("rotor-fault-70", 1.9, "hex")
    assert np.array_equal(prm[:, layout.slice("rotor_effectiveness")], np.ones((2, 6)))
    prm, base, layout = run_to("rotor-fault-70", 2.0, "hex")
    assert np.allclose(prm[:, layout.slice("rotor_effectiveness")], [0.7, 1, 1, 1, 1, 1])
    prm, base, layout = run_to("battery-sag", 1.0)  # halfway down the ramp to 60 %
    assert np.allclose(prm[:, layout.start("voltage_max")], 0.8 * base[layout.start("voltage_max")])
    prm, base, layout = run_to("payload-change", 2.5)
    assert np.allclose(prm[:, layout.start("mass")], 1.2 * base[layout.start("mass")])
    assert np.all(prm[:, layout.start("nu0")] > base[layout.start("nu0")])  # the inflow follows the weight


def test_scenarios_needing_set_parameter_are_skipped_without_it(monkeypatch):
    from multirotor_gym.envs.simulation import BatchedSimulation

    monkeypatch.delattr(BatchedSimulation, "set_parameter")
    s = select("standard-v0", ["rotor-fault-70"])[0]
    with pytest.raises(NotImplementedError, match="set_parameter"):
        make_scenario_env(s, "quad_x", 1)
    r = run_suite(make_controller("cascaded"), scenarios=["battery-sag", "payload-change"], progress=False)
    assert r["scenarios"] == {}
    assert set(r["skipped"]) == {"battery-sag", "payload-change"}
    assert "needs set_parameter" in results_table([r])
    assert "(needs set_parameter: declared, not run)" in describe_suite()


def test_clear_errors_for_unknown_scenarios_and_wrong_shapes():
    with pytest.raises(ValueError, match=r"unknown scenario\(s\) \['nope'\].*valid: \['hover-hold'"):
        run_suite(make_controller("cascaded"), scenarios=["hover-hold", "nope"], progress=False)
    with pytest.raises(ValueError, match="unknown suite"):
        run_suite(make_controller("cascaded"), suite="standard-v9", progress=False)
    with pytest.raises(ValueError, match=r"controller 'constant' returned actions of shape \(4,\); expected \(2, 4\)"):
        run_suite(Hover(shape=(4,)), scenarios=["hover-hold"], repeats=2, progress=False, durations=DUR)
    with pytest.raises(ValueError, match="unknown controller"):
        make_controller("pid9000")
    ok = run_suite(Hover(), scenarios=["hover-hold"], repeats=2, progress=False, durations=DUR)
    assert ok["scenarios"]["hover-hold"]["metrics"]["success"]["mean"] == 0.0


def test_policy_controllers_fly_only_their_kind():
    from multirotor_gym.benchmark.protocol import PolicyController

    class Model:
        def predict(self, obs, deterministic=True):
            return np.zeros((obs.shape[0], 4), dtype=np.float32), None

    p = PolicyController(Model(), env_id="multirotor_gym/WindHover-v0", env_kwargs={"observation_frame": "heading"})
    r = run_suite(p, scenarios=["hover-hold", "circle-fast"], repeats=1, progress=False, durations=DUR)
    assert "hover-hold" in r["scenarios"] and "circle-fast" in r["skipped"]
    assert p.env_kwargs() == {"observation_frame": "heading"}
    # What the policy observes and commands travels with it; the training conditions do not.
    trained = {"error_integral": 2.0, "error_integral_radius": 0.5, "action": "rotor_speed", "randomize": 0.2}
    p = PolicyController(Model(), env_kwargs={**trained, "obs_noise": 0.01, "wind": "light"})
    assert p.env_kwargs() == {k: v for k, v in trained.items() if k != "randomize"}
    r = run_suite(p, scenarios=["hover-hold"], repeats=1, progress=False, durations=DUR)
    assert "hover-hold" in r["scenarios"]  # the scenario env took the speed action


def test_report_and_cli(tmp_path, capsys):
    out = tmp_path / "bench"
    args = ["--scenarios", "hover-hold", "step-yaw-90", "--repeats", "1", "--out", str(out), "--quiet"]
    assert cli_main(args + ["--no-plots"]) == 0
    files = sorted(p.name for p in out.iterdir())
    assert files == ["cascaded_quad_x.json", "report.md"]
    a = load_results(out / "cascaded_quad_x.json")
    report = write_report([a, a], tmp_path / "rep")
    assert (tmp_path / "rep" / "traces_quad_x.png").is_file() and (tmp_path / "rep" / "metrics_quad_x.png").is_file()
    assert "| `step-yaw-90` | cascaded |" in report.read_text()
    assert "| `hover-hold` | success |" in compare_table(a, a)
    compact = compact_table([a], "quad_x")
    assert "| `step-yaw-90` | 100 %, " in compact and "| compute per control step |" in compact
    capsys.readouterr()
    assert (
        cli_main(
            [
                "--compare",
                str(out / "cascaded_quad_x.json"),
                str(out / "cascaded_quad_x.json"),
                "--out",
                str(tmp_path / "cmp"),
                "--no-plots",
            ]
        )
        == 0
    )
    assert "B - A" in capsys.readouterr().out
    for bad in (
        ["--scenarios", "nope"],
        ["--controller", "nope"],
        ["--vehicle", "nope"],
        ["--repeats", "0"],
        ["--compare", str(tmp_path / "missing.json"), str(tmp_path / "missing.json")],
        ["--bogus"],
    ):
        assert cli_main(bad + ["--out", str(tmp_path / "x")]) == 2
        err = capsys.readouterr().err
        assert err.startswith("multirotor-gym benchmark: error:") and err.count("\n") == 1
    assert cli_main(["--list"]) == 0
    assert "`tilt-recovery`" in capsys.readouterr().out
    assert math.isfinite(a["scenarios"]["step-yaw-90"]["timing"]["compute_ms_per_step"])
