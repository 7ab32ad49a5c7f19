"""``apprentice drive`` end to end on the tiny track."""

import rerun.chunk as rrc

from experiments.cli import main
from sim.driving import load_demonstrations


def test_drive_command_writes_recording_and_demonstrations(tmp_path, capsys):
    rrd, npz, xml = tmp_path / "drive.rrd", tmp_path / "demos.npz", tmp_path / "world.xml"
    code = main(["drive", "--track", "tiny", "--episodes", "2", "--seed", "3", "--rerun", str(rrd),
                 "--demonstrations", str(npz), "--mjcf", str(xml)])
    out = capsys.readouterr().out
    assert code == 0
    assert "finish rate 2/2" in out and "reward/step" in out and "wall contacts/step" in out
    trajs = load_demonstrations(npz)
    assert [t.seed for t in trajs] == [3, 4] and all(t.finished for t in trajs)
    entities = {str(c.entity_path) for c in rrc.RrdReader(rrd).stream()}
    assert {"/runs/centerline/0/car", "/runs/centerline/1/car", "/track/walls"} <= entities
    assert xml.read_text().startswith("<mujoco")


def test_drive_command_rejects_bad_input(capsys):
    assert main(["drive", "--track", "no-such-track", "--episodes", "1"]) == 2
    assert "unknown track" in capsys.readouterr().err


def test_drive_command_records_continuous_demonstrations(tmp_path, capsys):
    rrd, npz = tmp_path / "drive.rrd", tmp_path / "demos.npz"
    code = main(["drive", "--track", "tiny", "--controller", "centerline-continuous", "--episodes", "2",
                 "--rerun", str(rrd), "--demonstrations", str(npz)])
    out = capsys.readouterr().out
    assert code == 0 and "continuous commands" in out and "finish rate 2/2" in out
    trajs = load_demonstrations(npz)
    assert all(t.commands.ndim == 2 and t.commands.shape[1] == 2 for t in trajs)
    assert {"/runs/centerline-continuous/0/car"} <= {str(c.entity_path) for c in rrc.RrdReader(rrd).stream()}
