"""Tests of scenario files (ftsmc_pin.scenario): validation before anything is simulated."""

from __future__ import annotations

import numpy as np
import pytest

from ftsmc_pin.errors import FtsmcError, ScenarioError, StateError
from ftsmc_pin.scenario import (
    SCENARIO_DIR,
    load_scenario,
    parse_scenario,
    prepare,
    robot_scenario,
    run_prepared,
)

EXAMPLE2 = SCENARIO_DIR / "paper_example2.toml"


def write(tmp_path, text, name="s.toml"):
    path = tmp_path / name
    path.write_text(text)
    return path


def example2_text(**replace):
    text = EXAMPLE2.read_text()
    for old, new in replace.items():
        assert old in text, old
        text = text.replace(old, new)
    return text


def test_shipped_scenarios_load():
    """Every shipped scenario parses and names its controllers."""
    files = sorted(SCENARIO_DIR.glob("*.toml"))
    assert {f.stem for f in files} >= {"paper_example1", "paper_example2"}
    for f in files:
        sc = load_scenario(f)
        assert sc.controllers and sc.options.duration > 0


def test_example2_is_the_paper_setting():
    """paper_example2: 20 s at 1 ms, q(0) = (1, 0.2), q̇(0) = 0, FTSMC and Boukattaya."""
    sc = load_scenario("paper_example2")
    assert sc.options.duration == 20.0 and sc.options.dt == 1e-3
    assert sc.q0 == (1.0, 0.2) and sc.v0 == (0.0, 0.0)
    assert sc.controller_names == ("ftsmc", "boukattaya")
    prep = prepare(sc)
    ref0 = prep.system.reference.sample(0.0)
    # Eq. 51 at t = 0: 0.2 + 0.2 cos(−0.2) and 0.2 cos(−0.2) − 0.2
    np.testing.assert_allclose(ref0.q, [0.2 + 0.2 * np.cos(0.2), 0.2 * np.cos(0.2) - 0.2])
    np.testing.assert_allclose(prep.system.disturbance.value(0.0), [2.0, 5.0])  # Eq. 50, t = 0


def test_unknown_key_is_an_error(tmp_path):
    """An unknown key anywhere is an error that names it and lists the valid ones."""
    path = write(tmp_path, example2_text(**{"substeps = 1": "substeps = 1\ndurashun = 3"}))
    with pytest.raises(ScenarioError, match=r"unknown key\(s\) 'durashun'.*valid keys"):
        load_scenario(path)
    path = write(tmp_path, example2_text(**{'kind = "robot"': 'kind = "robot"\ncolour = 1'}))
    with pytest.raises(ScenarioError, match=r"unknown key\(s\) 'colour' in \[system\]"):
        load_scenario(path)


def test_a_misspelt_key_names_the_closest_valid_one(tmp_path):
    """A typo is named with the valid key it is closest to, at the top level, in a
    controller entry and in [reference] (whose check runs when the scenario is prepared)."""
    from ftsmc_pin.scenario import prepare

    path = write(tmp_path, example2_text(**{"substeps = 1": "substeps = 1\nduraton = 3"}))
    with pytest.raises(
        ScenarioError, match=r"'duraton' in the top level \(did you mean 'duration'\?\)"
    ):
        load_scenario(path)
    path = write(tmp_path, example2_text(**{'type = "ftsmc"': 'typ = "ftsmc"'}))
    with pytest.raises(ScenarioError, match=r"needs a 'type'.*'typ'.*did you mean 'typ' → 'type'"):
        load_scenario(path)
    path = write(tmp_path, example2_text(**{'type = "paper_eq51"': 'typ = "paper_eq51"'}))
    with pytest.raises(ScenarioError, match=r"\[reference\] needs a 'type'.*did you mean 'type'"):
        prepare(load_scenario(path))


def test_wrong_length_initial_state_fails_before_simulating(tmp_path):
    """q(0) with three entries for a two-joint arm fails in prepare(), naming the joints."""
    path = write(tmp_path, example2_text(**{"q = [1.0, 0.2]": "q = [1.0, 0.2, 0.3]"}))
    sc = load_scenario(path)
    with pytest.raises(StateError, match="3 entries but the system has 2 controlled joints"):
        prepare(sc)


def test_printed_omega_is_rejected_unless_opted_in(tmp_path):
    """Ω = 0.4 (Example 2 as printed) is rejected with the reason; the opt-in preset accepts it."""
    text = example2_text(
        **{'preset = "example2"': 'preset = "example2"\n[controllers.sliding]\nomega = 0.4'}
    )
    with pytest.raises(ScenarioError, match=r"(?i)omega.*0\.4"):
        prepare(load_scenario(write(tmp_path, text)))
    text = example2_text(**{'preset = "example2"': 'preset = "example2_printed"'})
    prep = prepare(load_scenario(write(tmp_path, text)))
    assert "ftsmc" in prep.controllers


def test_unknown_controller_and_scenario_names():
    """Unknown names list the valid ones."""
    with pytest.raises(ScenarioError, match="shipped scenarios: .*paper_example2"):
        load_scenario("no_such_scenario")
    with pytest.raises(ScenarioError, match="unknown controller 'pid'"):
        prepare(load_scenario("paper_example2"), controllers=["pid"])


def test_bad_controller_parameter_names_the_controller(tmp_path):
    """A misspelled gain fails with the controller's name and the valid keys."""
    text = example2_text(**{'type = "boukattaya"': 'type = "boukattaya"\nkay = 3'})
    with pytest.raises(FtsmcError, match="kay"):
        prepare(load_scenario(write(tmp_path, text)))


def test_absurd_gain_blows_up_and_keeps_partial_result(tmp_path):
    """An absurd gain makes the run diverge; the partial result is returned and saves."""
    text = example2_text(
        **{'preset = "example2"': 'preset = "example2"\n[controllers.sliding]\nalpha5 = 1e7'}
    )
    prep = prepare(load_scenario(write(tmp_path, text)), controllers=["ftsmc"], duration=2.0)
    res = run_prepared(prep, "ftsmc")
    assert res.status == "diverged", res.message
    assert 0 < res.n_samples < 2001
    saved = res.save(tmp_path / "ftsmc.npz")
    assert saved.stat().st_size > 0


def test_pendulum_scenario_prepares_all_four_controllers():
    """paper_example1: the pendulum with the FTSMC and the three baselines, IV1."""
    prep = prepare(load_scenario("paper_example1"))
    assert list(prep.controllers) == ["ftsmc", "li_cai", "yang_yang", "ve_standin"]
    np.testing.assert_allclose(prep.system.q0, [1.0])
    np.testing.assert_allclose(prep.system.v0, [0.5])


def test_initial_offset_and_torque_limit_from_urdf():
    """The default robot scenario starts 0.1 rad off y_des(0) and limits torques to the URDF's."""
    sc = robot_scenario("ur5")
    prep = prepare(sc, duration=0.01)
    ref0 = prep.system.reference.sample(0.0)
    np.testing.assert_allclose(prep.system.q0 - ref0.q, 0.1)
    np.testing.assert_allclose(prep.options.torque_limit, prep.system.robot.effort_limit)


def test_q_and_offset_together_are_rejected():
    """[initial] takes q or offset, not both."""
    data = {
        "duration": 1.0,
        "system": {"kind": "pendulum"},
        "reference": {"type": "paper_example1"},
        "initial": {"q": [1.0], "offset": 0.1},
        "controllers": [{"type": "li_cai"}],
    }
    with pytest.raises(ScenarioError, match="either 'q' or 'offset'"):
        parse_scenario(data)


def test_per_joint_gains_in_a_scenario(tmp_path):
    """[controllers.sliding] and [controllers.observer] take one value per joint."""
    text = example2_text(
        **{
            'preset = "example2"': 'preset = "example2"\n[controllers.sliding]\n'
            "theta1 = [1.5, 2.0]\nalpha5 = [1.0, 3.0]\n[controllers.observer]\nl3 = [21.0, 30.0]"
        }
    )
    prep = prepare(load_scenario(write(tmp_path, text)), controllers=["ftsmc"])
    ctrl = prep.controllers["ftsmc"]
    np.testing.assert_array_equal(ctrl.sliding_params.vector("theta1", 2), [1.5, 2.0])
    np.testing.assert_array_equal(ctrl.sliding_params.vector("alpha5", 2), [1.0, 3.0])
    np.testing.assert_array_equal(ctrl.observer_params.vector("l3", 2), [21.0, 30.0])
    text = example2_text(
        **{'preset = "example2"': 'preset = "example2"\n[controllers.sliding]\ntheta1 = [1, 2, 3]'}
    )
    with pytest.raises(FtsmcError, match="theta1"):
        prepare(load_scenario(write(tmp_path, text)), controllers=["ftsmc"])


@pytest.mark.parametrize(
    ("old", "new", "match"),
    [
        ("duration = 20.0", 'duration = "x"', r"duration must be a number"),
        ("substeps = 1 ", "substeps = 1.5 ", r"substeps must be an integer"),
        ("band = 1e-3", 'band = "a"', r"band must be a number"),
        ('kind = "robot"', 'kind = "robot"', None),
    ],
)
def test_scalars_are_type_checked(tmp_path, old, new, match):
    """Wrong types in scalar keys fail with the key's name, never a raw traceback."""
    if match is None:
        text = example2_text() + '\n[simulation]\naccelerometer = "false"\n'
        match = r"accelerometer must be true or false"
    else:
        text = example2_text(**{old: new})
    with pytest.raises(ScenarioError, match=match):
        load_scenario(write(tmp_path, text))


def test_gain_block_that_is_not_a_table_and_bad_ftsmc_options(tmp_path):
    """sliding = 5, a wrong-length theta1_hat0 and a non-numeric t_obs fail clearly."""
    for extra, match in (
        ("sliding = 5", "must be a table of gains"),
        ("theta1_hat0 = [1.0, 2.0, 3.0]", "theta1_hat0"),
        ('t_obs = "x"', "t_obs"),
    ):
        text = example2_text(**{'preset = "example2"': f'preset = "example2"\n{extra}'})
        with pytest.raises(ScenarioError, match=match):
            prepare(load_scenario(write(tmp_path, text)), controllers=["ftsmc"])


# ---------------------------------------------------------------------------------------------
# Issue 14: every bad scenario input gets its named error


def test_non_utf8_and_binary_scenario_files(tmp_path):
    """A Latin-1 file or a binary file: a ScenarioError, not a UnicodeDecodeError."""
    latin = tmp_path / "latin.toml"
    latin.write_bytes(example2_text().replace("Example 2", "Exemple 2 é").encode("latin-1"))
    with pytest.raises(ScenarioError, match="not a text file in UTF-8"):
        load_scenario(latin)
    binary = tmp_path / "bin.toml"
    binary.write_bytes(bytes(range(256)) * 4)
    with pytest.raises(ScenarioError, match="UTF-8|NUL bytes"):
        load_scenario(binary)
    nul = tmp_path / "nul.toml"
    nul.write_bytes(b"duration = 1.0\x00\n")
    with pytest.raises(ScenarioError, match="NUL bytes"):
        load_scenario(nul)


def test_negative_seed_is_refused(tmp_path):
    path = write(tmp_path, example2_text() + "\n[simulation]\nseed = -1\n")
    with pytest.raises(ScenarioError, match=r"seed = -1 must be an integer >= 0"):
        load_scenario(path)


def test_torque_limit_of_the_wrong_length(tmp_path):
    path = write(tmp_path, example2_text() + "\n[simulation]\ntorque_limit = [1.0, 2.0, 3.0]\n")
    with pytest.raises(ScenarioError, match=r"torque_limit has 3 entries but the system has 2"):
        prepare(load_scenario(path))


def test_a_string_where_a_table_is_expected(tmp_path):
    """system = "two_link_arm" (and the other tables) name the table."""
    text = 'name = "t"\nduration = 1.0\nsystem = "two_link_arm"\n'
    text += '[reference]\ntype = "paper_eq51"\n[[controllers]]\ntype = "ftsmc"\n'
    with pytest.raises(ScenarioError, match=r"system must be a table.*str 'two_link_arm'"):
        load_scenario(write(tmp_path, text))
    text = 'simulation = "fast"\n' + example2_text()
    with pytest.raises(ScenarioError, match="simulation must be a table"):
        load_scenario(write(tmp_path, text))


def test_duration_not_a_multiple_of_dt(tmp_path):
    """duration = 0.0015 with dt = 0.001 used to run to 0.002 s silently."""
    path = write(tmp_path, example2_text(**{"duration = 20.0": "duration = 0.0015"}))
    with pytest.raises(ScenarioError, match=r"not a whole number of control periods.*0\.001 or"):
        load_scenario(path)
    with pytest.raises(ScenarioError, match="whole number"):
        prepare(load_scenario("paper_example2"), duration=0.0015)


def test_input_gain_floor_must_be_positive(tmp_path):
    path = write(tmp_path, example2_text() + "\n[simulation]\ninput_gain_floor = -1\n")
    with pytest.raises(ScenarioError, match=r"input_gain_floor = -1 must be a finite number > 0"):
        load_scenario(path)


def test_log_every_is_checked(tmp_path):
    for bad in ("0", "-3", "2.5", '"10"', "true"):
        path = write(tmp_path, example2_text() + f"\n[simulation]\nlog_every = {bad}\n")
        with pytest.raises(ScenarioError, match="log_every must be an integer >= 1"):
            load_scenario(path)
    path = write(tmp_path, example2_text() + "\n[simulation]\nlog_every = 10\n")
    assert load_scenario(path).log_every == 10


def test_unsafe_names_are_refused(tmp_path):
    """Names that become file names: controller names, case labels, the scenario name."""
    from ftsmc_pin.errors import UnsafeName

    for old, new in (
        ('type = "ftsmc"', 'type = "ftsmc"\nname = "../escaped"'),
        ('type = "ftsmc"', 'type = "ftsmc"\nname = "a/b"'),
        ('name = "paper_example2"', 'name = "/abs/dir"'),
        ('name = "paper_example2"', 'name = "two words"'),
    ):
        with pytest.raises(UnsafeName, match="cannot be used as a file name"):
            load_scenario(write(tmp_path, example2_text(**{old: new})))
    text = (SCENARIO_DIR / "paper_example1.toml").read_text().replace('"IV1"', '"../IV1"')
    with pytest.raises(UnsafeName, match=r"initial_conditions\]\] #1 label"):
        load_scenario(write(tmp_path, text))


def test_csv_reference_resolves_from_the_scenario_folder(tmp_path, monkeypatch):
    """A relative CSV path is read from the scenario's folder, whatever the current folder."""
    folder = tmp_path / "scen"
    folder.mkdir()
    t = np.linspace(0.0, 2.0, 21)
    rows = ["t,joint1,joint2"] + [f"{x},{0.1 * np.sin(x)},{0.2 * np.cos(x)}" for x in t]
    (folder / "traj.csv").write_text("\n".join(rows) + "\n")
    text = example2_text(**{'type = "paper_eq51"': 'type = "csv"\npath = "traj.csv"'})
    path = write(folder, text)
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    monkeypatch.chdir(elsewhere)
    prep = prepare(load_scenario(path))
    np.testing.assert_allclose(prep.system.reference.sample(0.0).q, [0.0, 0.2], atol=1e-12)


def test_memory_estimate_refuses_before_allocating():
    """1e9 s at 1 ms on 2 joints: a MemoryBudgetError naming log_every, in no time."""
    from ftsmc_pin.errors import MemoryBudgetError
    from ftsmc_pin.result import ARRAY_FIELDS
    from ftsmc_pin.scenario import check_memory, estimate_log

    sc = load_scenario("paper_example2").with_duration(1e9)
    est = estimate_log(sc.options, 2)
    vectors = len(ARRAY_FIELDS) - 1  # a sample: the time t and one nv-vector per logged field
    assert est.samples == 10**12 + 1 and est.nbytes == est.samples * (2 * vectors * 8 + 8)
    with pytest.raises(MemoryBudgetError, match=r"log_every = \d+ \(or --log-every \d+\)"):
        prepare(sc)
    assert estimate_log(sc.options, 2, log_every=1000).samples == 10**9 + 1
    check_memory(sc.options.__class__(duration=1e5), 2, log_every=100, budget=1024**3)
