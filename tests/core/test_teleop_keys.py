"""The keyboard teleop's key handling (the terminal part needs a real terminal; see README)."""
from ctroad.cli.teleop_cmd import KeyState


def test_arrows_and_letters_walk_turn_and_stop():
    k = KeyState(turn_hold_s=0.3)
    assert k.feed("\x1b[A", 0.0) and (k.speed, k.turn) == (1.0, 0.0)
    assert k.feed("\x1b[Da", 0.1) and (k.speed, k.turn) == (1.0, 0.8)  # turning keeps walking
    assert k.feed("", 0.5) and k.turn == 0.0                          # a turn ends with its key
    assert k.feed("s", 0.6) and k.speed == -1.0
    assert k.feed(" ", 0.7) and (k.speed, k.turn) == (0.0, 0.0)
    assert not k.feed("wq", 0.8)                                      # q quits
