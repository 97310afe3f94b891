"""``cli.main``: an error message is printed literally (square brackets in it are text, not rich markup)."""

from __future__ import annotations

from pathlib import Path

import pytest

from amosctl.cli import main


@pytest.mark.parametrize("name", ["x[/b].toml", "[mboard].toml", "a[bold]b.toml"])
def test_bracketed_path_in_an_error_is_printed_verbatim(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], name: str
) -> None:
    missing = tmp_path / "sub[dir]" / name
    with pytest.raises(SystemExit) as exc:
        main(["profiles", "validate", str(missing)])
    assert exc.value.code == 2
    err = capsys.readouterr().err
    assert "Traceback" not in err
    assert name in err.replace("\n", "")
    assert "sub[dir]" in err.replace("\n", "")
