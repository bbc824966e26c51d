"""Serial chains from URDF: the Panda's URDF against its DH table, and hostile URDFs."""

import numpy as np
import pytest

import aej
from aej.errors import SpecError
from codegen import cli as gen_cli
from codegen.urdf import chain_joints

HEADER = '<?xml version="1.0"?>\n'


def test_the_urdf_panda_is_the_dh_panda():
    urdf, dh = aej.load_robot("panda_urdf"), aej.load_robot("panda_position")
    assert urdf.limits == {f"panda_joint{k}": dh.limits[f"q{k}"] for k in range(1, 8)}
    rng = np.random.default_rng(42)
    low = np.array([dh.limits[j][0] for j in dh.joints])
    high = np.array([dh.limits[j][1] for j in dh.joints])
    for q in rng.uniform(low, high, (50, 7)):
        np.testing.assert_allclose(urdf.task_position(q), dh.task_position(q), atol=1e-12, rtol=0)
        _, J_a, _ = urdf.linearize(dh.task_position(q), q)
        _, J_b, _ = dh.linearize(dh.task_position(q), q)
        np.testing.assert_allclose(J_a, J_b, atol=1e-12, rtol=0)


def test_the_urdf_panda_solves_as_the_dh_one(root):
    for method in ("pinv", "adaptive"):
        a = aej.solve(aej.load_task(root / "tasks" / "panda_urdf_circle.yaml"), method)
        b = aej.solve(aej.load_task(root / "tasks" / "panda_position_circle.yaml"), method)
        assert a.complete and b.complete
        np.testing.assert_allclose(a.joints, b.joints, atol=1e-9, rtol=0)


def test_against_an_independent_urdf_library(root):
    yourdfpy = pytest.importorskip("yourdfpy", reason="yourdfpy is an optional dev dependency")
    robot = yourdfpy.URDF.load(str(root / "robots" / "panda.urdf"), load_meshes=False)
    model = aej.load_robot("panda_urdf")
    rng = np.random.default_rng(7)
    for q in rng.uniform(-1, 1, (10, 7)):
        robot.update_cfg(q)
        T = robot.get_transform("panda_link8", "panda_link0")
        np.testing.assert_allclose(model.task_position(q), T[:3, 3], atol=1e-12)


def _urdf(tmp_path, body):
    path = tmp_path / "arm.urdf"
    path.write_text(HEADER + body)
    return path


def _joint(name, parent, child, kind="revolute", extra=""):
    return (f'<joint name="{name}" type="{kind}"><parent link="{parent}"/>'
            f'<child link="{child}"/><origin xyz="0 0 0.1" rpy="0 0 0"/><axis xyz="0 0 1"/>'
            f'{extra}</joint>\n')


@pytest.mark.parametrize("body, message", [
    ('<!DOCTYPE robot [<!ENTITY a "aaaa">]><robot name="x"/>', "DTDs, entities"),
    ('<!DOCTYPE r [<!ENTITY x SYSTEM "file:///etc/passwd">]><robot>&x;</robot>', "refused"),
    ('<robot name="x">\n<link name="a"/>\n' + _joint("j1", "a", "tip", extra='<mimic joint="j0"/>')
     + "</robot>", "mimic joints are not supported"),
    ('<robot name="x">\n' + _joint("j1", "a", "tip", kind="floating") + "</robot>",
     "type 'floating' is not supported"),
    ('<robot name="x">\n' + _joint("j1", "a", "tip").replace('xyz="0 0 0.1"', 'xyz="0 0 zero"')
     + "</robot>", "arm.urdf:3: <origin> xyz: 'zero' is not a number"),
    ('<robot name="x">\n' + _joint("j1", "a", "b") + "</robot>",
     r"no link 'tip' \(--tip\); links: a, b"),
    ('<robot name="x">\n<joint name="j1"', "not well-formed XML"),
    ('<robt name="x"/>', "root element is <robot>"),
])
def test_hostile_or_broken_urdfs_are_refused_in_one_line(tmp_path, body, message):
    path = _urdf(tmp_path, body)
    with pytest.raises(SpecError, match=message) as caught:
        chain_joints(path, "a", "tip")
    assert "\n" not in str(caught.value)


def test_joints_named_inside_transmission_and_ros2_control_blocks_are_not_kinematic(tmp_path):
    # ROS 2 URDFs name every joint again inside <ros2_control> and <transmission>.
    body = ('<robot name="x">\n<link name="a"/>\n'
            '<ros2_control name="hw" type="system"><joint name="j1">'
            '<command_interface name="position"/></joint></ros2_control>\n'
            + _joint("j1", "a", "b") + _joint("j2", "b", "tip") +
            '<transmission name="t1"><joint name="j1"><hardwareInterface>x</hardwareInterface>'
            '</joint></transmission>\n</robot>')
    joints, _ = chain_joints(_urdf(tmp_path, body), "a", "tip")
    assert [j.name for j in joints] == ["j1", "j2"]


def test_a_starter_robot_file_from_a_urdf_generates(tmp_path, root, capsys):
    starter = tmp_path / "arm.yaml"
    assert gen_cli.main(["--from-urdf", str(root / "robots" / "panda.urdf"), "--base",
                         "panda_link0", "--tip", "panda_link8", "--out", str(starter)]) == 0
    assert gen_cli.main([str(starter), "--out", str(tmp_path / "gen")]) == 0
    model = aej.load_robot(str(starter), tmp_path / "gen")
    assert model.joints == tuple(f"panda_joint{k}" for k in range(1, 8)) and model.r == 4
    q = model.configurations["home"]
    np.testing.assert_allclose(model.task_position(q),
                               aej.load_robot("panda_urdf").task_position(q), atol=1e-12)
    assert gen_cli.main(["--from-urdf", str(root / "robots" / "panda.urdf"), "--base",
                         "panda_link0", "--tip", "panda_link8", "--out", str(starter)]) == 2
    assert "does not overwrite" in capsys.readouterr().err


def test_a_changed_urdf_makes_its_model_stale(tmp_path, root):
    robots = tmp_path / "robots"
    robots.mkdir()
    for name in ("panda.urdf", "panda_urdf.yaml"):
        (robots / name).write_bytes((root / "robots" / name).read_bytes())
    gen = tmp_path / "gen"
    assert gen_cli.main([str(robots / "panda_urdf.yaml"), "--out", str(gen)]) == 0
    aej.load_robot(str(robots / "panda_urdf.yaml"), gen)
    (robots / "panda.urdf").write_text((robots / "panda.urdf").read_text().replace("0.333", "0.334"))
    with pytest.raises(aej.SpecError, match="stale"):
        aej.load_robot(str(robots / "panda_urdf.yaml"), gen)


def test_a_chain_that_cannot_move_its_tip_everywhere_is_refused(tmp_path, capsys):
    """Every axis along x and every link along z: the tip moves in the y-z plane only, the
    task Jacobian is singular everywhere, and --from-urdf refuses it in one line."""
    joints = "".join(
        f'<joint name="j{i}" type="revolute"><parent link="l{i - 1}"/><child link="l{i}"/>'
        f'<origin xyz="0 0 0.3"/><axis xyz="1 0 0"/><limit lower="-2" upper="2"/></joint>'
        for i in range(1, 5))
    links = "".join(f'<link name="l{i}"/>' for i in range(5))
    urdf = tmp_path / "flat.urdf"
    urdf.write_text(f'<robot name="flat">{links}{joints}</robot>')
    code = gen_cli.main(["--from-urdf", str(urdf), "--base", "l0", "--tip", "l4", "--out",
                         str(tmp_path / "robots" / "flat.yaml")])
    err = capsys.readouterr().err.strip()
    assert code == 2 and len(err.splitlines()) == 1
    assert "cannot move its tip along every position direction" in err
    assert not (tmp_path / "robots" / "flat.yaml").exists()
