"""The ``nidmpc`` command (nidmpc.cli): the registry, ``paper`` and ``run --simulate``."""

from __future__ import annotations

import argparse
import json
import socket
from pathlib import Path

import pytest

from nidmpc.cli import COMMANDS, Command, build_parser, main
from nidmpc.loop.log import LOG_COLUMNS, REAL_TIME_COLUMNS, read_log

# The columns of ticks.csv that do not depend on the wall clock.
TIMELESS = [c for c in LOG_COLUMNS if c not in REAL_TIME_COLUMNS]


def _rows(folder: Path) -> list[list[str]]:
    lines = (folder / "ticks.csv").read_text(encoding="utf-8").splitlines()
    header = lines[0].split(",")
    keep = [header.index(c) for c in TIMELESS]
    return [[cells[i] for i in keep] for cells in (line.split(",") for line in lines[1:])]


def test_paper_and_run_simulate_give_the_same_ticks_bit_for_bit(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """One tick serves both: the same controllers through the paper experiment and through
    ``nidmpc run --simulate`` log the same numbers, to the last bit."""
    paper, run = tmp_path / "paper", tmp_path / "run"
    assert (
        main(["paper", "--duration", "2", "--no-figures", "--quiet", "--output", str(paper)]) == 0
    )
    command = ["run", "--simulate", "3", "--compare", "static,pmpc_paper,pmpc_converged"]
    command += ["--duration", "2", "--saturation", "none", "--plant-saturation", "clipped"]
    command += ["--pose", "0.4,0,1.5707963267948966"] * 3
    assert main([*command, "--no-figures", "--quiet", "--output", str(run)]) == 0
    ours, theirs = _rows(paper), _rows(run)
    assert len(ours) == 3 * 61
    assert ours == theirs
    capsys.readouterr()


def test_paper_command_writes_the_loops_files_and_its_metrics(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "paper"
    status = main(["paper", "--duration", "1.0", "--output", str(out)])
    assert status == 0
    printed = capsys.readouterr()
    assert str(out.resolve()) in printed.out
    assert "mean ||xbar - r|| (m)" in printed.out
    names = ["static", "pmpc_paper", "pmpc_converged"]
    log = read_log(out)
    assert log.ticks == 31 and [log.robot_controller(i) for i in range(3)] == names
    assert float(log.robot(0)["t"][0]) == 0.0
    summary = json.loads((out / "summary.json").read_text(encoding="utf-8"))
    assert summary["end"] == "completed" and summary["ticks"] == 31
    meta = json.loads((out / "run.json").read_text(encoding="utf-8"))
    assert meta["experiment"]["beta"] == 0.01
    table = (out / "metrics.md").read_text(encoding="utf-8")
    assert "| mean l (m) |" in table and "| pmpc_converged |" in table.splitlines()[0] + " |"
    import matplotlib.image

    for figure in ["angular_velocity", "path", "tracking_error", "wheel_speeds"]:
        image = matplotlib.image.imread(out / f"{figure}.png")
        assert image.ndim == 3 and image.shape[0] > 100
    image = matplotlib.image.imread(out / "parameter_and_horizon.png")
    assert image.shape[0] > 100


def test_progress_display_reports_the_run(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    main(["paper", "--duration", "0.5", "--controllers", "static", "--no-figures",
          "--output", str(tmp_path)])  # fmt: skip
    err = capsys.readouterr().err
    assert "16/16" in err and "[####################]" in err


def test_options_have_one_syntax(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    parser = build_parser()
    for command in ("paper", "sweep"):
        args = parser.parse_args([command, "--l-bounds", "0.02,0.4", "--pose", "1,2,3"])
        assert args.l_bounds == (0.02, 0.4) and args.pose == (1.0, 2.0, 3.0)
    args = parser.parse_args(["run", "--simulate", "1", "--l-bounds", "0.02,0.4"])
    from nidmpc.cli.run import _profile

    assert args.l_bounds == (0.02, 0.4) and _profile(args) == "gritsbot"
    for command in ("paper", "run"):
        args = parser.parse_args([command, "--simulate", "1"] if command == "run" else [command])
        assert {"alpha", "beta", "dt_bounds", "backend", "output", "quiet", "profile"} <= set(
            vars(args)
        )
    with pytest.raises(SystemExit):
        parser.parse_args(["paper", "--l-bounds", "0.01"])
    assert "LO,HI" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        parser.parse_args(["paper", "--profile", "gritsbot_x"])
    capsys.readouterr()
    assert parser.parse_args(["paper", "--profile", "gternal"]).profile == "gternal"


def test_a_new_subcommand_is_one_registration() -> None:
    calls: list[int] = []

    def add(parser: argparse.ArgumentParser) -> None:
        parser.add_argument("--count", type=int, default=1)

    def handler(args: argparse.Namespace) -> int:
        calls.append(args.count)
        return 0

    parser = build_parser([*COMMANDS, Command("count", "count things", add, handler)])
    args = parser.parse_args(["count", "--count", "3"])
    assert args.handler(args) == 0
    assert calls == [3]
    assert {c.name for c in COMMANDS} >= {"paper", "sweep", "run"}


def test_bad_options_exit_2_with_a_message(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    assert main(["paper", "--beta", "2", "--output", str(tmp_path)]) == 2
    assert "beta" in capsys.readouterr().err
    assert main(["run", "--simulate", "0", "--output", str(tmp_path)]) == 2
    assert "1..64" in capsys.readouterr().err


def test_real_boards_default_to_gritsbot_x_and_refuse_the_papers_gritsbot(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """The paper's GRITSbot firmware speaks its own Wi-Fi protocol: on real ports it is refused
    before any port is opened; ``--board`` goes only with ``--emulate``."""
    from nidmpc.cli.run import _profile

    parser = build_parser()
    port = ["run", "--port", "/dev/nonexistent", "--tracker", "127.0.0.1:1"]
    assert _profile(parser.parse_args(port)) == "gritsbot-x"
    assert _profile(parser.parse_args(["run", "--emulate", "2", "--board", "gternal"])) == "gternal"
    assert _profile(parser.parse_args(["run", "--emulate", "2", "--board", "gritsbot-x3"])) == (
        "gritsbot-x"
    )
    assert _profile(parser.parse_args(["run", "--simulate", "2"])) == "gritsbot"
    assert main([*port, "--profile", "gritsbot", "--output", str(tmp_path / "a")]) == 2
    assert "its own Wi-Fi protocol" in capsys.readouterr().err
    assert main(["run", "--simulate", "1", "--board", "gternal", "--output", str(tmp_path)]) == 2
    assert "--board" in capsys.readouterr().err


@pytest.mark.timeout(180)
def test_run_exit_status_tells_a_degraded_run_from_a_clean_one(
    gritsbot_sim: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """0 only for a clean run; 3 when a robot's link failed (its board stopped answering at
    t = 2 s, so its stop is not confirmed either), naming that robot and not the other."""
    base = ["run", "--emulate", "2", "--time-scale", "4", "--duration", "5", "--no-figures"]
    base += ["--quiet", "--board-timeout", "1.0"]
    assert main([*base, "--output", str(tmp_path / "clean")]) == 0
    assert "degraded" not in capsys.readouterr().err
    dead = ["--emulator-args", "--stop-answering-after 1:2", "--output", str(tmp_path / "dead")]
    assert main([*base, *dead]) == 3
    err = capsys.readouterr().err
    assert "nidmpc run: degraded: robot 1: " in err and "stop not confirmed" in err
    assert "degraded: robot 0" not in err
    summary = json.loads((tmp_path / "dead" / "summary.json").read_text(encoding="utf-8"))
    assert summary["end"] == "completed" and summary["per_robot"][0]["link_errors"] == 0


def test_output_refuses_a_run_folder_and_never_writes_through_a_link(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    run = ["run", "--simulate", "1", "--duration", "0.2", "--no-figures", "--quiet"]
    out = tmp_path / "out"
    assert main([*run, "--output", str(out)]) == 0
    rows = (out / "ticks.csv").read_text(encoding="utf-8")
    (out / "notes.txt").write_text("mine", encoding="utf-8")
    capsys.readouterr()
    assert main([*run, "--duration", "0.1", "--output", str(out)]) == 2  # refused, untouched
    assert "folder exists and is not empty; pass --overwrite" in capsys.readouterr().err
    assert (out / "ticks.csv").read_text(encoding="utf-8") == rows
    assert main([*run, "--duration", "0.1", "--output", str(out), "--overwrite"]) == 0
    assert (out / "ticks.csv").read_text(encoding="utf-8") != rows
    assert (out / "notes.txt").read_text(encoding="utf-8") == "mine"
    victim = tmp_path / "victim.txt"
    victim.write_text("must survive", encoding="utf-8")
    (out / "ticks.csv").unlink()
    (out / "ticks.csv").symlink_to(victim)
    capsys.readouterr()
    assert main([*run, "--output", str(out), "--overwrite"]) == 1
    assert "ticks.csv is a symbolic link" in capsys.readouterr().err
    assert victim.read_text(encoding="utf-8") == "must survive"


def test_sweep_on_two_workers_writes_the_sequential_table(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    tables = []
    for workers in ("1", "2"):
        folder = tmp_path / f"workers-{workers}"
        assert main(["sweep", "--duration", "1", "--betas", "0.01,0.95", "--l-uppers", "0.5",
                     "--workers", workers, "--no-figures", "--quiet",
                     "--output", str(folder)]) == 0  # fmt: skip
        tables.append((folder / "sweep.csv").read_bytes())
    assert tables[0] == tables[1] and tables[0].count(b"\n") == 3
    assert "| 0.95 | 0.5 |" in capsys.readouterr().out


@pytest.mark.parametrize(
    ("extra", "message"),
    [
        (["--workers", "0"], "'0': expected a whole number of processes >= 1"),
        (["--workers", "two"], "'two': expected a whole number of processes >= 1"),
        (["--scheduler", "localhost"], "scheduler 'localhost': expected the address"),
    ],
)
def test_sweep_refuses_bad_workers_and_schedulers(
    extra: list[str], message: str, capsys: pytest.CaptureFixture[str]
) -> None:
    with pytest.raises(SystemExit) as exited:
        main(["sweep", *extra])
    assert exited.value.code == 2
    assert message in capsys.readouterr().err


def test_sweep_names_a_scheduler_it_cannot_use(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    address = "tcp://127.0.0.1:8786"
    assert main(["sweep", "--workers", "2", "--scheduler", address, "--output", str(tmp_path)]) == 2
    assert f"workers = 2 with scheduler {address}" in capsys.readouterr().err
    assert main(["sweep", "--scheduler-timeout", "0", "--output", str(tmp_path)]) == 2
    assert "timeout = 0.0" in capsys.readouterr().err
    pytest.importorskip("distributed", reason="no dask.distributed (the cluster extra)")
    with socket.socket() as probe:  # a port nothing listens on: bound, then released
        probe.bind(("127.0.0.1", 0))
        port = probe.getsockname()[1]
    address = f"tcp://127.0.0.1:{port}"
    assert main(["sweep", "--scheduler", address, "--scheduler-timeout", "1",
                 "--output", str(tmp_path)]) == 2  # fmt: skip
    assert f"nidmpc sweep: scheduler {address}: no Dask scheduler answered within 1 s" in (
        capsys.readouterr().err
    )
    assert not any(tmp_path.iterdir())  # nothing was run
