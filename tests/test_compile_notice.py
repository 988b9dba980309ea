"""Every command that compiles says so first, with the time it takes (app.cli.common.warn_if_compiling)."""

from __future__ import annotations

import os

import pytest

from app.cli import common
from app.model import task_space  # noqa: F401  (its kernels made before exists is replaced)
from app.sim import closed_loop


def test_a_controller_files_kernels_count_as_compiling(monkeypatch: pytest.MonkeyPatch) -> None:
    real = os.path.exists
    monkeypatch.setattr(closed_loop.os.path, "exists", lambda p: "task_space" not in str(p) and real(p))
    assert not closed_loop.kernels_cached(controller_file=True)
    assert closed_loop.kernels_cached(controller_file=False) == real(
        closed_loop.rk4_steps._cache._cache_file._index_path  # type: ignore[attr-defined]
    )


@pytest.mark.parametrize("controller_file", [False, True])
def test_the_notice_names_the_kernels_and_the_time(
    monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str], controller_file: bool
) -> None:
    monkeypatch.setattr(closed_loop, "kernels_cached", lambda controller_file=False: False)
    common.warn_if_compiling(controller_file=controller_file)
    err = capsys.readouterr().err
    assert "compiling" in err and common.COMPILE_SECONDS[controller_file] in err
    assert ("controller file" in err) == controller_file
    common.warn_if_compiling(quiet=True, controller_file=controller_file)
    assert capsys.readouterr().err == ""
    monkeypatch.setattr(closed_loop, "kernels_cached", lambda controller_file=False: True)
    common.warn_if_compiling(controller_file=controller_file)
    assert capsys.readouterr().err == ""


def test_run_says_so_before_the_controller_file_loads(
    monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str], tmp_path: os.PathLike[str]
) -> None:
    """The file's worker compiles as it starts: the notice must come before it, not after the run."""
    from app.cli import main
    from app.errors import MMLabError

    monkeypatch.setattr(closed_loop, "kernels_cached", lambda controller_file=False: not controller_file)

    def load(controller: str) -> None:
        raise MMLabError("stopped where the file would load")

    monkeypatch.setattr(common, "trust_controller_file", load)
    import app.cli.run as run

    monkeypatch.setattr(run, "trust_controller_file", load)
    path = os.path.join(tmp_path, "mine.py")
    with open(path, "w") as f:
        f.write("def control(obs):\n    return None\n")
    with pytest.raises(SystemExit):
        main(["run", "--controller", path, "--duration", "0.1"])
    err = capsys.readouterr().err
    assert "controller file's loop" in err and err.index("compiling") < err.index("stopped where the file would load")
