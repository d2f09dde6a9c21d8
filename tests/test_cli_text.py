"""What the command line tells a newcomer: help texts in plain words."""

from __future__ import annotations

import pytest

from wcfmi import cli

SPHINX_MARKUP = ("``", ":func:", ":class:", ":mod:", ":meth:", ":data:", ":attr:")


@pytest.mark.parametrize("verb", [[], ["run"], ["build"], ["info"], ["validate"], ["drive-sim"]])
def test_help_texts_are_plain_text_without_sphinx_markup(verb: list[str], capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit) as exit_:
        cli.main([*verb, "--help"])
    assert exit_.value.code == 0
    text = capsys.readouterr().out
    assert text.startswith(f"usage: wcfmi {' '.join(verb)}".rstrip()), text[:80]
    found = [markup for markup in SPHINX_MARKUP if markup in text]
    assert not found, f"{found} in the help of wcfmi {' '.join(verb)}:\n{text}"
