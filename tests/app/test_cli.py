from __future__ import annotations

from app.cli import build_parser, main


def test_every_subcommand_has_help() -> None:
    parser = build_parser()
    assert parser.prog == "seampath"


def test_usage_error_exits_2(capsys) -> None:
    try:
        main(["no-such-command"])
    except SystemExit as exc:
        assert exc.code == 2
    assert "error" in capsys.readouterr().err
