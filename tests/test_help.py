"""Every command's --help states every option with a help text, its default when it has one and its
unit; the road spec keys are documented; the inner-loop analyses have their own help."""

from __future__ import annotations

import argparse

import pytest

from suspension.cli import build_parser, main

FLAGS = (argparse._StoreTrueAction, argparse._StoreFalseAction, argparse._HelpAction, argparse._VersionAction,
         argparse._StoreConstAction, argparse._CountAction)


def _parsers(parser: argparse.ArgumentParser, name: str = "suspension"):
    """(name, parser) of the top parser and every (sub)command under it."""
    yield name, parser
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            for child_name, child in action.choices.items():
                yield from _parsers(child, f"{name} {child_name}")


def _default_texts(default) -> set[str]:
    texts = {str(default)}
    if isinstance(default, float):
        texts.add(f"{default:g}")
    return texts


def help_gaps(parser: argparse.ArgumentParser) -> list[str]:
    """Every option (but -h) of every command with no help text, or with a non-None default its help
    does not state; an option hidden in one command must be shown in a sibling (inner-loop's analyses)."""
    gaps = []
    shown: dict[str, set[str]] = {}
    hidden = []
    for name, p in _parsers(parser):
        for a in p._actions:
            if isinstance(a, (argparse._HelpAction, argparse._SubParsersAction)):
                continue
            what = f"{name} {a.option_strings[0] if a.option_strings else a.dest}"
            parent = name.rsplit(" ", 1)[0]
            if a.help == argparse.SUPPRESS:
                hidden.append((parent, a.dest, what))
                continue
            shown.setdefault(parent, set()).add(a.dest)
            if not (a.help or "").strip():
                gaps.append(f"{what}: no help")
            elif a.default not in (None, argparse.SUPPRESS) and not isinstance(a, FLAGS):
                text = a.help % {**vars(a), "prog": p.prog} if "%" in a.help else a.help
                if "default" not in text or not any(t in text for t in _default_texts(a.default)):
                    gaps.append(f"{what}: default {a.default!r} not stated")
            elif isinstance(a, argparse._StoreTrueAction) and "default" not in a.help:
                gaps.append(f"{what}: a flag's help should say what happens without it (default: ...)")
    gaps += [f"{what}: hidden and shown nowhere beside it" for parent, dest, what in hidden
             if dest not in shown.get(parent, set())]
    return gaps


def test_every_option_has_help_and_its_default():
    assert help_gaps(build_parser()) == []


def test_the_check_sees_a_missing_help_and_a_missing_default():
    p = argparse.ArgumentParser(prog="x")
    sub = p.add_subparsers()
    c = sub.add_parser("c")
    c.add_argument("--a", default=3.0, help="a length, m")
    c.add_argument("--b")
    c.add_argument("--c", type=int, default=2, help="a count (default 2)")
    c.add_argument("--d", help=argparse.SUPPRESS)
    assert help_gaps(p) == ["suspension c --a: default 3.0 not stated", "suspension c --b: no help",
                            "suspension c --d: hidden and shown nowhere beside it"]


def test_help_documents_the_road_spec_keys_and_units(capsys):
    with pytest.raises(SystemExit) as e:
        main(["simulate", "--help"])
    assert e.value.code == 0
    text = " ".join(capsys.readouterr().out.split())
    for needle in ("side = the track carrying it, both | left (FL, RL) | right (FR, RR)",
                   "start_m = where the feature begins, m ahead of the front axle",
                   "ramp_m (m over which it fades in", "ramp_m=0.05", "speed_mps (m/s)",
                   "--road SPEC required", "(default: passive)", "simulated time, s (default 3)",
                   "--out DIR output folder, required", "--decimate N", "(default: csv)", "--quiet"):
        assert needle in text, needle


@pytest.mark.parametrize("analysis,own,other", [
    ("tracking", ["--theta-factor", "--road", "--controller", "--duration"], ["--masses", "--law"]),
    ("frequency", ["--masses", "--law"], ["--theta-factor", "--road", "--controller", "--duration"]),
])
def test_each_inner_loop_analysis_has_its_own_help(capsys, analysis, own, other):
    with pytest.raises(SystemExit) as e:
        main(["inner-loop", analysis, "--help"])
    assert e.value.code == 0
    text = capsys.readouterr().out
    assert all(o in text for o in own) and not any(o in text for o in other)


def test_quiet_is_accepted_by_every_command():
    leaves = [(name, p) for name, p in _parsers(build_parser())
              if not any(isinstance(a, argparse._SubParsersAction) for a in p._actions)]
    assert len(leaves) >= 6
    for name, p in leaves:
        assert "--quiet" in p._option_string_actions, name


def test_quiet_before_or_after_a_nested_command_name():
    parser = build_parser()
    for argv in (["--quiet", "inner-loop", "frequency", "--out", "x"],
                 ["inner-loop", "--quiet", "frequency", "--out", "x"],
                 ["inner-loop", "frequency", "--quiet", "--out", "x"]):
        assert parser.parse_args(argv).quiet is True, argv
    assert parser.parse_args(["inner-loop", "frequency", "--out", "x"]).quiet is False
